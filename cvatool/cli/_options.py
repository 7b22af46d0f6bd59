"""Options shared by the commands that read logs or identify agents.

Declared once as ``Annotated`` types so that ``identify``, ``classify`` and
the batch commands spell and document them the same way.  The mapping
options (``--map``, ``--map-file``, ``--stamp``, ``--rate``, ``--clock``,
``--max-age``, ``--gap``) are taken by every command that reads a log;
:func:`mapping_from` builds the library's
:class:`~cvatool.io.mapping.Mapping` from them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated, Literal

import typer

from ..errors import MappingError, OptionError
from ..ident.options import SearchOptions
from ..jobs.batch import default_jobs
from ._app import usage_error

if TYPE_CHECKING:
    from ..io.mapping import Mapping

Procedure = Literal["paper", "aic"]
LRule = Literal["smallest-sufficient", "min-aic", "n-stable", "cv-1se"]
Windows = Literal["paired", "per-l"]
FutureInputs = Literal["project", "keep"]
ExecutorName = Literal["process", "dask"]

LogsArg = Annotated[
    list[str],
    typer.Argument(
        metavar="LOG...",
        help="Logs (Parquet, MCAP, ROS bags; by content), globs such as 'runs/*.mcap', "
        "or - (stdin).",
        show_default=False,
    ),
]
AgentOpt = Annotated[
    list[str] | None,
    typer.Option("--agent", help="Only this agent (= --outputs 'y.AGENT.*'); repeatable."),
]
InputsOpt = Annotated[
    str | None,
    typer.Option("--inputs", metavar="GLOBS", help="Input columns: globs (default u.*)."),
]
OutputsOpt = Annotated[
    str | None,
    typer.Option("--outputs", metavar="GLOBS", help="Output columns: globs (default y.*)."),
]
LMaxOpt = Annotated[int, typer.Option("--l-max", min=1, help="Largest past horizon l searched.")]
KOpt = Annotated[
    int | None,
    typer.Option("--k", min=1, help="Future horizon k (default: k = l; docs/notes.md, note 3)."),
]
LOpt = Annotated[int | None, typer.Option("--l", min=1, help="Fix the past horizon l.")]
NOpt = Annotated[int | None, typer.Option("--n", min=1, help="Fix the state order n.")]
ProcedureOpt = Annotated[
    Procedure,
    typer.Option(
        "--procedure",
        help="paper: the paper's step 2 over l = 1, 2, ...; aic: argmin AIC over the (l, n) grid.",
    ),
]
LRuleOpt = Annotated[
    LRule,
    typer.Option(
        "--l-rule",
        help="Step 2(b) when no n passes the threshold (docs/notes.md, note 12; "
        "min-aic = the literal reading; cv-1se = cross-validation by episodes instead of "
        "step 2, no threshold).",
    ),
]
ThresholdOpt = Annotated[
    float,
    typer.Option("--threshold", help="Step 2(a): stop at the first l with log|R| below this."),
]
WindowsOpt = Annotated[
    Windows,
    typer.Option(
        "--windows",
        help="paired: compare l with l+1 on the same windows (docs/notes.md, note 11); "
        "per-l: each l its own.",
    ),
]
FutureInputsOpt = Annotated[
    FutureInputs,
    typer.Option(
        "--future-inputs",
        help="project: condition on future inputs before the SVD (docs/notes.md, note 9); "
        "keep: the paper literally.",
    ),
]
JsonOpt = Annotated[
    bool, typer.Option("--json", help="Write JSON lines (one per log and agent) to stdout.")
]
JobsOpt = Annotated[
    int,
    typer.Option("--jobs", "-j", min=1, help="Logs processed in parallel (default: the cores)."),
]
ExecutorOpt = Annotated[
    ExecutorName,
    typer.Option("--executor", help="process: local processes; dask: a Dask cluster."),
]
SchedulerOpt = Annotated[
    str | None,
    typer.Option(
        "--scheduler",
        metavar="ADDRESS",
        help="Dask scheduler address (tcp://host:8786); without it a local cluster is started.",
    ),
]
DEFAULT_JOBS = default_jobs()


def search_options(
    *,
    l_max: int,
    k: int | None,
    l: int | None,
    n: int | None,
    procedure: str,
    l_rule: str,
    threshold: float,
    windows: str,
    future_inputs: str,
) -> SearchOptions:
    """Build the identification options from the command-line values (a usage error if bad)."""
    try:
        return SearchOptions(
            procedure=procedure,  # type: ignore[arg-type]
            l_rule=l_rule,  # type: ignore[arg-type]
            threshold=threshold,
            windows=windows,  # type: ignore[arg-type]
            future_inputs=future_inputs,  # type: ignore[arg-type]
            l_max=max(l_max, l) if l is not None else l_max,
            l=l,
            n=n,
            k=k,
        )
    except OptionError as err:
        raise usage_error(err) from None


MapOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--map",
        metavar="COLUMN=TOPIC:FIELD",
        help="For a ROS bag or foreign MCAP: fill COLUMN (u.NAME, y.AGENT.NAME, truth.OBJ.NAME, "
        "reward, done, truncated, episode) from a message field, e.g. "
        "u.v=/cmd_vel:twist.linear.x; repeatable. inspect --fields lists the fields.",
        show_default=False,
    ),
]
MapFileOpt = Annotated[
    str | None,
    typer.Option(
        "--map-file",
        metavar="FILE.toml",
        help="The --map pairs (a TOML table named map) and time options (stamp, rate, clock, "
        "max_age, gap) in a TOML file; flags given too override it.",
    ),
]
StampOpt = Annotated[
    Literal["header", "log"] | None,
    typer.Option(
        "--stamp",
        help="Message times: header (header.stamp where the type has one; the default) "
        "or log (the recorder's log time).",
        show_default=False,
    ),
]
RateOpt = Annotated[
    float | None,
    typer.Option("--rate", metavar="HZ", help="Grid: one tick every 1/HZ s in each episode."),
]
ClockOpt = Annotated[
    str | None,
    typer.Option(
        "--clock",
        metavar="TOPIC",
        help="Grid: one tick per message of TOPIC (default without --rate: the first "
        "output's topic).",
    ),
]
MaxAgeOpt = Annotated[
    float | None,
    typer.Option(
        "--max-age",
        metavar="SECONDS",
        help="A held value older than this is not observed (default 1.5 grid periods).",
    ),
]
GapOpt = Annotated[
    float | None,
    typer.Option(
        "--gap",
        metavar="SECONDS",
        help="No mapped message for this long starts a new episode "
        "(default 10 grid periods, at least 1 s).",
    ),
]


def mapping_from(
    pairs: list[str] | None,
    map_file: str | None,
    *,
    stamp: str | None = None,
    rate: float | None = None,
    clock: str | None = None,
    max_age: float | None = None,
    gap: float | None = None,
) -> Mapping | None:
    """Build the mapping from the flags, or None when none of them was given.

    A bad ``--map`` pair or time value is a usage error (exit 2); a bad map
    file is reported by the caller's ``reported_errors`` (exit 1, file named).
    """
    from ..io.mapping import Mapping  # here: --help imports no pyarrow

    timing = {"--stamp": stamp, "--rate": rate, "--clock": clock, "--max-age": max_age,
              "--gap": gap}  # fmt: skip
    if not pairs and map_file is None:
        given = [k for k, v in timing.items() if v is not None]
        if given:
            raise typer.BadParameter(f"{given[0]} needs --map or --map-file")
        return None
    base = Mapping.from_toml(map_file) if map_file is not None else None
    try:
        if base is None:
            return Mapping.parse(
                pairs or [],
                stamp=stamp or "header",  # type: ignore[arg-type]
                rate=rate,
                clock=clock,
                max_age=max_age,
                gap=gap,
            )
        return base.merged(
            pairs or [],
            stamp=stamp,  # type: ignore[arg-type]
            rate=rate,
            clock=clock,
            max_age=max_age,
            gap=gap,
        )
    except MappingError as err:
        raise typer.BadParameter(str(err)) from err

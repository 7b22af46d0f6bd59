"""Options shared by the commands that read logs or identify agents.

Declared once as ``Annotated`` types so that ``identify``, ``classify`` and
the batch commands spell and document them the same way.
"""

from __future__ import annotations

from typing import Annotated, Literal

import typer

from ..errors import OptionError
from ..ident.options import SearchOptions
from ..jobs.batch import default_jobs
from ._app import usage_error

Procedure = Literal["paper", "aic"]
LRule = Literal["smallest-sufficient", "min-aic", "n-stable", "cv-1se"]
Windows = Literal["paired", "per-l"]
FutureInputs = Literal["project", "keep"]
ExecutorName = Literal["process", "dask"]

LogsArg = Annotated[
    list[str],
    typer.Argument(
        metavar="LOG...",
        help="Logs (Parquet or MCAP, by content), globs such as 'runs/*.mcap', or - (stdin).",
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

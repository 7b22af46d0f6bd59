"""The options that map a foreign log (ROS bag, other MCAP) onto columns, shared by commands.

``--map``, ``--map-file`` and the time options are declared once here; a
command takes them all and calls :func:`mapping_from`, which builds the
library's :class:`~cvatool.io.mapping.Mapping` (validated there).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated, Literal

import typer

from ..errors import MappingError

if TYPE_CHECKING:
    from ..io.mapping import Mapping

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
        help="The --map pairs ([map] table) and time options (stamp, rate, clock, max_age, gap) "
        "in a TOML file; flags given too override it.",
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

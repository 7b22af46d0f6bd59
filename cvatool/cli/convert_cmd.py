"""``cvatool convert IN OUT``: Parquet <-> MCAP, lossless, atomic."""

from __future__ import annotations

import typer

from ._app import app, reported_errors, warning_line
from ._options import (
    ClockOpt,
    GapOpt,
    MapFileOpt,
    MapOpt,
    MaxAgeOpt,
    RateOpt,
    StampOpt,
    mapping_from,
)
from .inspect_cmd import SALVAGE_HELP


@app.command()
def convert(
    src: str = typer.Argument(..., metavar="IN", help="Log to read (Parquet or MCAP, or -)."),
    dst: str = typer.Argument(
        ..., metavar="OUT", help="Log to write: .mcap, .parquet or .pq (- = Parquet on stdout)."
    ),
    salvage: bool = typer.Option(False, "--salvage", help=SALVAGE_HELP),
    maps: MapOpt = None,
    map_file: MapFileOpt = None,
    stamp: StampOpt = None,
    rate: RateOpt = None,
    clock: ClockOpt = None,
    max_age: MaxAgeOpt = None,
    gap: GapOpt = None,
) -> None:
    """Convert a log between Parquet and MCAP (chosen by OUT's extension), losslessly.

    A ROS bag or foreign MCAP becomes a cvatool log through --map (see
    inspect --fields): the mapped fields aligned on one grid, with where
    each column came from in the metadata (cvatool.mapping).  OUT appears
    only when complete: nothing is left behind on failure.
    """
    from .. import io

    mapping = mapping_from(maps, map_file, stamp=stamp, rate=rate, clock=clock,
                           max_age=max_age, gap=gap)  # fmt: skip
    with reported_errors():
        io.write_log_format(dst)
        if io.is_foreign(src, mapping):
            assert mapping is not None
            for w in io.write_mapped(src, dst, mapping):
                warning_line(w)
            return
        log = io.read_log(src, salvage=salvage)
        salvaged = log.metadata.get(io.SALVAGED_KEY)
        io.write_log(log, dst)
    if salvaged is not None:
        warning_line(f"{src}: salvaged {salvaged} messages before the cut")

"""``cvatool convert IN OUT``: Parquet <-> MCAP, lossless, atomic; a foreign log through --map."""

from __future__ import annotations

from typing import Annotated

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
from ._output import ToOpt, log_output, log_summary
from ._progress import reading_bar
from .inspect_cmd import SALVAGE_HELP


@app.command()
def convert(
    src: str = typer.Argument(
        ..., metavar="IN", help="Log to read (Parquet or MCAP, or -; a ROS bag or MCAP with --map)."
    ),
    dst: str = typer.Argument(
        ...,
        metavar="OUT",
        help="Log to write: .mcap, .parquet or .pq (or --to); - or /dev/stdout = standard "
        "output (Parquet unless --to mcap; never a terminal).",
    ),
    salvage: bool = typer.Option(False, "--salvage", help=SALVAGE_HELP),
    to: ToOpt = None,
    as_json: Annotated[
        bool,
        typer.Option(
            "--json", help="Print the summary (output, format, rows, episodes, seconds) as JSON."
        ),
    ] = False,
    foxglove: Annotated[
        bool | None,
        typer.Option(
            "--foxglove/--no-foxglove",
            help="MCAP output of a simulator log: rebuild its Foxglove topics from its columns, "
            "as sim writes them (on by default; rendered images are not redrawn).",
        ),
    ] = None,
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
    only when complete: nothing is left behind on failure.  Ends with a
    summary: rows, episodes and seconds (on stderr when OUT is standard
    output).
    """
    import time

    from .. import io
    from ..sim.foxglove_mcap import rewrite_channels

    start = time.perf_counter()
    mapping = mapping_from(maps, map_file, stamp=stamp, rate=rate, clock=clock,
                           max_age=max_age, gap=gap)  # fmt: skip
    with reported_errors():
        target, fmt = log_output(dst, to, param_hint="OUT")
        if as_json and target == "-":
            raise typer.BadParameter(
                "--json needs OUT to be a file: the summary and the "
                "log would share standard output",
                param_hint="'--json'",
            )
        if io.is_foreign(src, mapping):
            assert mapping is not None
            if fmt == "parquet" and target != "-" and io.write_log_format(target) == "parquet":
                # Rows stream to Parquet: memory stays bounded whatever the bag's size.
                for w in io.write_mapped(src, target, mapping):
                    warning_line(w)
                rows, episodes = _parquet_counts(target)
                log_summary(
                    target, fmt, rows, episodes, time.perf_counter() - start, as_json, input=src
                )
                return
        with reading_bar():
            log = io.read_log(src, salvage=salvage, mapping=mapping)
        salvaged = log.metadata.get(io.SALVAGED_KEY)
        extra = rewrite_channels(log, fmt, foxglove=foxglove)
        io.write_log(log, target, format=fmt, extra_channels=extra)
    if salvaged is not None:
        warning_line(f"{src}: salvaged {salvaged} messages before the cut")
    episodes = int(log.table["episode"].nunique())
    seconds = time.perf_counter() - start
    log_summary(target, fmt, len(log.table), episodes, seconds, as_json, input=src)


def _parquet_counts(path: str) -> tuple[int, int]:
    """Rows and episodes of a Parquet log just written (its episode column only)."""
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    episode = pq.read_table(path, columns=["episode"]).column("episode")
    return len(episode), len(pc.unique(episode))

"""``cvatool convert IN OUT``: Parquet <-> MCAP, lossless, atomic."""

from __future__ import annotations

import typer

from ._app import app, reported_errors, warning_line
from .inspect_cmd import SALVAGE_HELP


@app.command()
def convert(
    src: str = typer.Argument(..., metavar="IN", help="Log to read (Parquet or MCAP, or -)."),
    dst: str = typer.Argument(
        ..., metavar="OUT", help="Log to write: .mcap, .parquet or .pq (- = Parquet on stdout)."
    ),
    salvage: bool = typer.Option(False, "--salvage", help=SALVAGE_HELP),
) -> None:
    """Convert a log between Parquet and MCAP (chosen by OUT's extension), losslessly.

    OUT appears only when complete: nothing is left behind on failure.
    """
    from .. import io

    with reported_errors():
        io.write_log_format(dst)
        log = io.read_log(src, salvage=salvage)
        salvaged = log.metadata.get(io.SALVAGED_KEY)
        io.write_log(log, dst)
    if salvaged is not None:
        warning_line(f"{src}: salvaged {salvaged} messages before the cut")

"""``cvatool convert IN OUT``: Parquet <-> MCAP, lossless, atomic."""

from __future__ import annotations

from typing import Annotated

import typer

from ._app import app, reported_errors, warning_line
from ._output import ToOpt, log_output, summary
from ._progress import reading_bar
from .inspect_cmd import SALVAGE_HELP


@app.command()
def convert(
    src: str = typer.Argument(..., metavar="IN", help="Log to read (Parquet or MCAP, or -)."),
    dst: str = typer.Argument(
        ..., metavar="OUT",
        help="Log to write: .mcap, .parquet or .pq (or --to); - or /dev/stdout = standard "
             "output (Parquet unless --to mcap; never a terminal).",
    ),
    salvage: bool = typer.Option(False, "--salvage", help=SALVAGE_HELP),
    to: ToOpt = None,
    as_json: Annotated[bool, typer.Option(
        "--json", help="Print the summary (output, format, rows, episodes, seconds) as JSON.")]
    = False,
) -> None:
    """Convert a log between Parquet and MCAP (chosen by OUT's extension), losslessly.

    OUT appears only when complete: nothing is left behind on failure.  Ends
    with a summary: rows, episodes and seconds (on stderr when OUT is
    standard output).
    """
    import time

    from .. import io

    start = time.perf_counter()
    with reported_errors():
        target, fmt = log_output(dst, to, param_hint="OUT")
        if as_json and target == "-":
            raise typer.BadParameter("--json needs OUT to be a file: the summary and the "
                                     "log would share standard output", param_hint="'--json'")
        with reading_bar():
            log = io.read_log(src, salvage=salvage)
        salvaged = log.metadata.get(io.SALVAGED_KEY)
        io.write_log(log, target, format=fmt)
    if salvaged is not None:
        warning_line(f"{src}: salvaged {salvaged} messages before the cut")
    rows, seconds = len(log.table), time.perf_counter() - start
    episodes = int(log.table["episode"].nunique())
    where = "standard output" if target == "-" else target
    summary({"input": src, "output": target, "format": fmt, "rows": rows,
             "episodes": episodes, "seconds": round(seconds, 3)}, as_json,
            to_stderr=target == "-",
            text=f"{where}: {rows} rows, {episodes} episode{'s' * (episodes != 1)} "
                 f"({fmt}) in {seconds:.2f} s")

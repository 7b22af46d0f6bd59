"""``cvatool inspect LOG``: steps, episodes, timing and per-column figures of a log."""

from __future__ import annotations

import functools
import json
from typing import TYPE_CHECKING

import typer

from ..jobs.batch import expand_paths, run_ordered
from ._app import app, error_line, reported_errors, stdout_console, warning_line
from ._options import DEFAULT_JOBS, JobsOpt, LogsArg
from ._progress import progress_callback

if TYPE_CHECKING:
    from ..io import LogSummary

LOG_HELP = "Log file, Parquet or MCAP (found by content), or - for stdin."
AGENT_HELP = "Only this agent's outputs: the columns y.AGENT.*."
INPUTS_HELP = "Input columns to keep: comma-separated globs (default u.*)."
OUTPUTS_HELP = "Output columns to keep: comma-separated globs (default y.*)."
SALVAGE_HELP = "Read a truncated MCAP up to the cut (a warning says how much was recovered)."


def _num(x: float | None) -> str:
    return "-" if x is None else f"{x:.6g}"


def render(summary: LogSummary) -> None:
    """Print a summary as rich tables on stdout."""
    console = stdout_console()
    from rich.table import Table

    head = Table(title=f"{summary.source} ({summary.format})", show_header=False)
    head.add_column("what")
    head.add_column("value", justify="right")
    head.add_row("steps", str(summary.steps))
    head.add_row("episodes", str(summary.episodes))
    if summary.duration_s is not None:
        head.add_row("duration", f"{summary.duration_s:.6g} s")
        head.add_row("rate", f"{_num(summary.rate_hz)} Hz")
        head.add_row("timestamps", f"{summary.first_timestamp} .. {summary.last_timestamp} ns")
    else:
        head.add_row("timestamps", "none")
    console.print(head)
    cols = Table(title="columns")
    for name, justify in [
        ("column", "left"),
        ("agent", "left"),
        ("observed", "right"),
        ("min", "right"),
        ("max", "right"),
    ]:
        cols.add_column(name, justify=justify)  # type: ignore[arg-type]
    for c in summary.columns:
        agent = c.agent or ("(input)" if c.kind == "input" else "")
        if c.kind == "truth":
            agent = f"{c.agent} (truth)"
        seen = (f"{c.observed} true" if c.kind in ("done", "truncated")
                else f"{c.percent_observed:.1f}%")
        cols.add_row(c.name, agent, seen, _num(c.minimum), _num(c.maximum))
    console.print(cols)
    if summary.other_topics:
        other = Table(title="other topics (not read by analysis)")
        for name, justify in [("topic", "left"), ("schema", "left"), ("messages", "right")]:
            other.add_column(name, justify=justify)  # type: ignore[arg-type]
        for t in summary.other_topics:
            schema = t["schema"] or "(none)"
            other.add_row(t["topic"], f"{schema} ({t['message_encoding']})", str(t["messages"]))
        console.print(other)


@app.command()
def inspect(
    logs: LogsArg,
    as_json: bool = typer.Option(
        False, "--json", help="Print one JSON document per log (a line each) instead."
    ),
    agent: str | None = typer.Option(None, "--agent", help=AGENT_HELP),
    inputs: str | None = typer.Option(None, "--inputs", help=INPUTS_HELP),
    outputs: str | None = typer.Option(None, "--outputs", help=OUTPUTS_HELP),
    salvage: bool = typer.Option(False, "--salvage", help=SALVAGE_HELP),
    jobs: JobsOpt = DEFAULT_JOBS,
) -> None:
    """Show each log's steps, episodes, duration, rate and per-column figures.

    For every column: its agent, % observed, min and max.  The log is
    streamed, so any size fits in memory.
    """
    from .. import io

    with reported_errors():
        globs = io.column_globs(inputs=inputs, agent=agent, outputs=outputs)
        paths = expand_paths(logs)
        job = functools.partial(io.summarize, columns=globs, salvage=salvage)
        failed = False
        with progress_callback(len(paths)) as tick:
            for outcome in run_ordered(job, paths, jobs=jobs, on_done=tick):
                summary = outcome.value
                if summary is None:
                    failed = True
                    error_line(outcome.error or f"{outcome.item}: failed")
                    if as_json:
                        typer.echo(json.dumps({"log": outcome.item, "error": outcome.error}))
                    continue
                if summary.salvaged is not None:
                    warning_line(
                        f"{outcome.item}: salvaged {summary.salvaged} messages before the cut"
                    )
                if as_json:
                    typer.echo(json.dumps({"log": outcome.item, **summary.to_dict()}))
                else:
                    render(summary)
    if failed:
        raise typer.Exit(1)

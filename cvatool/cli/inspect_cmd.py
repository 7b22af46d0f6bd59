"""``cvatool inspect LOG``: steps, episodes, timing and per-column figures of a log."""

from __future__ import annotations

import functools
import json
from typing import TYPE_CHECKING

import typer

from ..jobs.batch import expand_paths, run_ordered
from ._app import app, error_line, reported_errors, warning_line
from ._options import DEFAULT_JOBS, JobsOpt, LogsArg
from ._output import Col, FormatOpt, JsonFlag, RowWriter, output_format, table
from ._progress import progress_callback, reading_bar

if TYPE_CHECKING:
    from ..io import LogSummary

LOG_HELP = "Log file, Parquet or MCAP (found by content), or - for stdin."
AGENT_HELP = "Only this agent's outputs: the columns y.AGENT.*."
INPUTS_HELP = "Input columns to keep: comma-separated globs (default u.*)."
OUTPUTS_HELP = "Output columns to keep: comma-separated globs (default y.*)."
SALVAGE_HELP = "Read a truncated MCAP up to the cut (a warning says how much was recovered)."


def _num(x: float | None) -> str:
    return "-" if x is None else f"{x:.6g}"


def head_rows(summary: LogSummary) -> list[dict[str, str]]:
    """The log's figures as (what, value) rows."""
    rows = [{"what": "steps", "value": str(summary.steps)},
            {"what": "episodes", "value": str(summary.episodes)}]
    if summary.duration_s is not None:
        rows += [{"what": "duration", "value": f"{summary.duration_s:.6g} s"},
                 {"what": "rate", "value": f"{_num(summary.rate_hz)} Hz"},
                 {"what": "timestamps",
                  "value": f"{summary.first_timestamp} .. {summary.last_timestamp} ns"}]
    else:
        rows.append({"what": "timestamps", "value": "none"})
    return rows


def column_rows(summary: LogSummary, log: str) -> list[dict[str, object]]:
    """One row per column: its kind, agent, observed count and share, min, max."""
    return [{"log": log, "column": c.name, "kind": c.kind, "agent": c.agent,
             "count": c.count, "observed": c.observed,
             "percent_observed": round(c.percent_observed, 3),
             "min": c.minimum, "max": c.maximum} for c in summary.columns]


def _seen(row: dict[str, object]) -> str:
    if row["kind"] in ("done", "truncated"):
        return f"{row['observed']} true"
    return f"{row['percent_observed']:.1f}%"


COLUMNS = (
    Col("column", "column", right=False),
    Col("kind", "kind", right=False),
    Col("percent_observed", "observed"),
    Col("min", "min", fmt=_num),
    Col("max", "max", fmt=_num),
)


def render(summary: LogSummary) -> None:
    """Print a summary as tables on stdout: the file name, its figures, its columns."""
    table(head_rows(summary), (Col("what", "what", right=False), Col("value", "value")),
          title=f"{summary.source} ({summary.format})", show_header=False)
    rows = column_rows(summary, summary.source)
    for r in rows:
        r["percent_observed"] = _seen(r)
    table(rows, COLUMNS)
    if summary.other_topics:
        other = [{"topic": t["topic"],
                  "schema": f"{t['schema'] or '(none)'} ({t['message_encoding']})",
                  "messages": t["messages"]} for t in summary.other_topics]
        table(other, (Col("topic", "topic", right=False), Col("schema", "schema", right=False),
                      Col("messages", "messages")),
              title="other topics (not read by analysis)")


@app.command()
def inspect(
    logs: LogsArg,
    fmt: FormatOpt = None,
    as_json: JsonFlag = False,
    agent: str | None = typer.Option(None, "--agent", help=AGENT_HELP),
    inputs: str | None = typer.Option(None, "--inputs", help=INPUTS_HELP),
    outputs: str | None = typer.Option(None, "--outputs", help=OUTPUTS_HELP),
    salvage: bool = typer.Option(False, "--salvage", help=SALVAGE_HELP),
    jobs: JobsOpt = DEFAULT_JOBS,
) -> None:
    """Show each log's steps, episodes, duration, rate and per-column figures.

    For every column: its kind (input, output, truth...), % observed, min and
    max.  The log is streamed, so any size fits in memory.  --format json
    prints one document per log; csv and tsv one row per column of each log.
    """
    from .. import io

    form = output_format(fmt, as_json)
    rows_out = RowWriter(form) if form in ("csv", "tsv") else None

    with reported_errors():
        globs = io.column_globs(inputs=inputs, agent=agent, outputs=outputs)
        paths = expand_paths(logs)
        job = functools.partial(io.summarize, columns=globs, salvage=salvage)
        failed = False
        with progress_callback(len(paths)) as tick, reading_bar(len(paths) == 1):
            for outcome in run_ordered(job, paths, jobs=jobs, on_done=tick):
                summary = outcome.value
                if summary is None:
                    failed = True
                    error_line(outcome.error or f"{outcome.item}: failed")
                    if form == "json":
                        typer.echo(json.dumps({"log": outcome.item, "error": outcome.error}))
                    continue
                if summary.salvaged is not None:
                    warning_line(
                        f"{outcome.item}: salvaged {summary.salvaged} messages before the cut"
                    )
                if form == "json":
                    typer.echo(json.dumps({"log": outcome.item, **summary.to_dict()}))
                elif rows_out is not None:
                    rows_out.write(column_rows(summary, outcome.item))
                else:
                    render(summary)
    if failed:
        raise typer.Exit(1)

"""``cvatool inspect LOG``: steps, episodes, timing and per-column figures of a log."""

from __future__ import annotations

import functools
import json
from typing import TYPE_CHECKING

import typer

from ..jobs.batch import expand_paths, run_ordered
from ._app import app, error_line, outcome_error, reported_errors, warning_line
from ._options import (
    DEFAULT_JOBS,
    ClockOpt,
    GapOpt,
    JobsOpt,
    LogsArg,
    MapFileOpt,
    MapOpt,
    MaxAgeOpt,
    RateOpt,
    StampOpt,
    mapping_from,
)
from ._output import Col, FormatOpt, JsonFlag, RowWriter, output_format, table
from ._progress import progress_callback, reading_bar

if TYPE_CHECKING:
    from ..io import LogSummary
    from ..io.foreign import LogTopics

LOG_HELP = "Log file, Parquet or MCAP (found by content), or - for stdin."
FIELDS_HELP = "For a ROS bag or foreign MCAP: list each topic's numeric fields (what --map names)."
AGENT_HELP = "Only this agent's outputs: the columns y.AGENT.*."
INPUTS_HELP = "Input columns to keep: comma-separated globs (default u.*)."
OUTPUTS_HELP = "Output columns to keep: comma-separated globs (default y.*)."
SALVAGE_HELP = "Read a truncated MCAP up to the cut (a warning says how much was recovered)."


def _num(x: float | None) -> str:
    return "-" if x is None else f"{x:.6g}"


def _ms(seconds: float | None) -> str:
    return "-" if seconds is None else f"{seconds * 1e3:.3g}"


TOPIC_COLUMNS = (
    Col("topic", "topic", right=False),
    Col("type", "type", right=False),
    Col("encoding", "encoding", right=False),
    Col("count", "count"),
)
TIMING_COLUMNS = (
    Col("topic", "topic", right=False),
    Col("times", "times", right=False),
    Col("hz", "Hz"),
    Col("period", "period"),
    Col("jitter", "jitter"),
    Col("p99", "p99"),
    Col("span", "span s"),
    Col("lag", "lag"),
)


def topic_rows(topics: LogTopics) -> list[dict[str, object]]:
    """One row per topic of a foreign log, its timing in seconds (for csv and tsv)."""
    return [
        {
            "log": topics.source,
            "topic": t.topic,
            "type": t.msgtype,
            "encoding": t.encoding,
            "count": t.timing.count,
            "times": t.stamp,
            "rate_hz": t.timing.rate_hz,
            "period_s": t.timing.period_s,
            "jitter_median_s": t.timing.jitter_median_s,
            "jitter_p99_s": t.timing.jitter_p99_s,
            "span_s": t.timing.span_s,
            "lag_median_s": t.lag_median_s,
        }
        for t in topics.topics
    ]


def render_topics(topics: LogTopics, fields: bool) -> None:
    """Print a foreign log's topics as ``ros2 bag info`` would, plus timing figures."""
    count = sum(t.timing.count for t in topics.topics)
    n = len(topics.topics)
    table([{"topic": t.topic, "type": t.msgtype, "encoding": t.encoding,
            "count": t.timing.count} for t in topics.topics], TOPIC_COLUMNS,
          title=f"{topics.source} ({topics.format}): {n} topic{'s' if n != 1 else ''}, "
                f"{count} messages")  # fmt: skip
    rows = []
    for t in topics.topics:
        tm = t.timing
        rows.append({"topic": t.topic, "times": "header" if t.stamp == "header.stamp" else "log",
                     "hz": "-" if tm.rate_hz is None else f"{tm.rate_hz:.4g}",
                     "period": _ms(tm.period_s), "jitter": _ms(tm.jitter_median_s),
                     "p99": _ms(tm.jitter_p99_s), "span": f"{tm.span_s:.4g}",
                     "lag": _ms(t.lag_median_s)})  # fmt: skip
    table(
        rows,
        TIMING_COLUMNS,
        title="timing, ms: jitter |interval - period| median and p99; lag log - header",
    )
    if not fields:
        return
    for t in topics.topics:
        frows = [{"field": path, "type": kind} for path, kind in t.fields or []]
        if t.error:
            frows.append({"field": f"({t.error})", "type": ""})
        table(
            frows,
            (
                Col("field", "field (--map TOPIC:FIELD)", right=False),
                Col("type", "type", right=False),
            ),
            title=f"{t.topic} ({t.msgtype})",
        )


def head_rows(summary: LogSummary) -> list[dict[str, str]]:
    """The log's figures as (what, value) rows."""
    rows = [
        {"what": "steps", "value": str(summary.steps)},
        {"what": "episodes", "value": str(summary.episodes)},
    ]
    if summary.duration_s is not None:
        rows += [
            {"what": "duration", "value": f"{summary.duration_s:.6g} s"},
            {"what": "rate", "value": f"{_num(summary.rate_hz)} Hz"},
            {
                "what": "timestamps",
                "value": f"{summary.first_timestamp} .. {summary.last_timestamp} ns",
            },
        ]
    else:
        rows.append({"what": "timestamps", "value": "none"})
    return rows


def column_rows(summary: LogSummary, log: str) -> list[dict[str, object]]:
    """One row per column: its kind, agent, observed count and share, min, max."""
    return [
        {
            "log": log,
            "column": c.name,
            "kind": c.kind,
            "agent": c.agent,
            "count": c.count,
            "observed": c.observed,
            "percent_observed": round(c.percent_observed, 3),
            "min": c.minimum,
            "max": c.maximum,
        }
        for c in summary.columns
    ]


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
    table(
        head_rows(summary),
        (Col("what", "what", right=False), Col("value", "value")),
        title=f"{summary.source} ({summary.format})",
        show_header=False,
    )
    rows = column_rows(summary, summary.source)
    for r in rows:
        r["percent_observed"] = _seen(r)
    table(rows, COLUMNS)
    if summary.other_topics:
        other = [
            {
                "topic": t["topic"],
                "schema": f"{t['schema'] or '(none)'} ({t['message_encoding']})",
                "messages": t["messages"],
            }
            for t in summary.other_topics
        ]
        table(
            other,
            (
                Col("topic", "topic", right=False),
                Col("schema", "schema", right=False),
                Col("messages", "messages"),
            ),
            title="other topics (not read by analysis)",
        )


@app.command()
def inspect(
    logs: LogsArg,
    fmt: FormatOpt = None,
    as_json: JsonFlag = False,
    agent: str | None = typer.Option(None, "--agent", help=AGENT_HELP),
    inputs: str | None = typer.Option(None, "--inputs", help=INPUTS_HELP),
    outputs: str | None = typer.Option(None, "--outputs", help=OUTPUTS_HELP),
    salvage: bool = typer.Option(False, "--salvage", help=SALVAGE_HELP),
    fields: bool = typer.Option(False, "--fields", help=FIELDS_HELP),
    jobs: JobsOpt = DEFAULT_JOBS,
    maps: MapOpt = None,
    map_file: MapFileOpt = None,
    stamp: StampOpt = None,
    rate: RateOpt = None,
    clock: ClockOpt = None,
    max_age: MaxAgeOpt = None,
    gap: GapOpt = None,
) -> None:
    """Show each log's steps, episodes, duration, rate and per-column figures.

    For every column: its kind (input, output, truth...), % observed, min and
    max.  The log is streamed, so any size fits in memory.  --format json
    prints one document per log; csv and tsv one row per column of each log.
    A ROS bag or foreign MCAP without --map: its topics (type, encoding,
    count, rate, interval jitter, span); with --fields, the numeric fields
    --map can name.  Uneven timing gets a warning on stderr.
    """
    from .. import io

    form = output_format(fmt, as_json)
    rows_out = RowWriter(form) if form in ("csv", "tsv") else None
    mapping = None
    if maps or map_file is not None or rate is not None or clock is not None or max_age or gap:
        mapping = mapping_from(maps, map_file, stamp=stamp, rate=rate, clock=clock,
                               max_age=max_age, gap=gap)  # fmt: skip
    with reported_errors():
        globs = io.column_globs(inputs=inputs, agent=agent, outputs=outputs)
        paths = expand_paths(logs)
        job = functools.partial(
            io.describe, columns=globs, salvage=salvage, mapping=mapping, fields=fields,
            stamp=stamp or "header",
        )  # fmt: skip
        failed = False
        with progress_callback(len(paths)) as tick, reading_bar(len(paths) == 1):
            for outcome in run_ordered(job, paths, jobs=jobs, on_done=tick):
                summary = outcome.value
                if summary is None:
                    failed = True
                    error_line(
                        outcome_error(outcome.item, outcome.error, outcome.error_type),
                        outcome.trace,
                    )
                    if form == "json":
                        typer.echo(json.dumps({"log": outcome.item, "error": outcome.error}))
                    continue
                if not isinstance(summary, io.LogSummary):  # a foreign log's topics
                    for w in summary.warnings():
                        warning_line(w)
                    if form == "json":
                        typer.echo(json.dumps(summary.to_dict()))
                    elif rows_out is not None:
                        rows_out.write(topic_rows(summary))
                    else:
                        render_topics(summary, fields)
                    continue
                if summary.salvaged is not None:
                    warning_line(
                        f"{outcome.item}: salvaged {summary.salvaged} messages before the cut"
                    )
                for w in summary.warnings:
                    warning_line(w)
                if form == "json":
                    typer.echo(json.dumps({"log": outcome.item, **summary.to_dict()}))
                elif rows_out is not None:
                    rows_out.write(column_rows(summary, outcome.item))
                else:
                    render(summary)
    if failed:
        raise typer.Exit(1)

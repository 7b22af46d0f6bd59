"""``cvatool inspect LOG``: steps, episodes, timing and per-column figures of a log."""

from __future__ import annotations

import functools
import json
from typing import TYPE_CHECKING

import typer

from ..jobs.batch import expand_paths, run_ordered
from ._app import (
    app,
    error_line,
    outcome_error,
    reported_errors,
    stdout_console,
    warning_line,
)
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
from ._progress import progress_callback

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


def render_topics(topics: LogTopics, fields: bool) -> None:
    """Print a foreign log's topics as ``ros2 bag info`` would, plus timing figures."""
    from rich.table import Table

    console = stdout_console()
    count = sum(t.timing.count for t in topics.topics)
    n = len(topics.topics)
    table = Table(title=f"{topics.source} ({topics.format}): {n} topic{'s' if n != 1 else ''}, "
                  f"{count} messages")  # fmt: skip
    for name, justify in [("topic", "left"), ("type", "left"), ("encoding", "left"),
                          ("count", "right")]:  # fmt: skip
        table.add_column(name, justify=justify)  # type: ignore[arg-type]
    for t in topics.topics:
        table.add_row(t.topic, t.msgtype, t.encoding, str(t.timing.count))
    console.print(table)
    timing = Table(title="timing, ms: jitter |interval - period| median and p99; lag log - header")
    for name in ("topic", "times", "Hz", "period", "jitter", "p99", "span s", "lag"):
        timing.add_column(name, justify="left" if name in ("topic", "times") else "right")
    for t in topics.topics:
        tm = t.timing
        timing.add_row(
            t.topic, "header" if t.stamp == "header.stamp" else "log",
            "-" if tm.rate_hz is None else f"{tm.rate_hz:.4g}",
            _ms(tm.period_s), _ms(tm.jitter_median_s), _ms(tm.jitter_p99_s),
            f"{tm.span_s:.4g}", _ms(t.lag_median_s),
        )  # fmt: skip
    console.print(timing)
    if not fields:
        return
    for t in topics.topics:
        ft = Table(title=f"{t.topic} ({t.msgtype})")
        ft.add_column("field (--map TOPIC:FIELD)")
        ft.add_column("type")
        for path, kind in t.fields or []:
            ft.add_row(path, kind)
        if t.error:
            ft.add_row(f"({t.error})", "")
        console.print(ft)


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

    For every column: its agent, % observed, min and max.  The log is
    streamed, so any size fits in memory.  A ROS bag or foreign MCAP
    without --map: its topics (type, encoding, count, rate, interval
    jitter, span); with --fields, the numeric fields --map can name.
    Uneven timing gets a warning on stderr.
    """
    from .. import io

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
        with progress_callback(len(paths)) as tick:
            for outcome in run_ordered(job, paths, jobs=jobs, on_done=tick):
                summary = outcome.value
                if summary is None:
                    failed = True
                    error_line(outcome_error(outcome.item, outcome.error, outcome.error_type))
                    if as_json:
                        typer.echo(json.dumps({"log": outcome.item, "error": outcome.error}))
                    continue
                if not isinstance(summary, io.LogSummary):  # a foreign log's topics
                    for w in summary.warnings():
                        warning_line(w)
                    if as_json:
                        typer.echo(json.dumps(summary.to_dict()))
                    else:
                        render_topics(summary, fields)
                    continue
                if summary.salvaged is not None:
                    warning_line(
                        f"{outcome.item}: salvaged {summary.salvaged} messages before the cut"
                    )
                for w in summary.warnings:
                    warning_line(w)
                if as_json:
                    typer.echo(json.dumps({"log": outcome.item, **summary.to_dict()}))
                else:
                    render(summary)
    if failed:
        raise typer.Exit(1)

"""``cvatool identify LOG...``: CVA with the paper's l/n search, per agent, per log."""

from __future__ import annotations

import functools
import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from ..jobs.batch import Outcome, expand_paths, run_ordered
from ._app import app, error_line, outcome_error, reported_errors, warning_line
from ._options import (
    DEFAULT_JOBS,
    AgentOpt,
    ClockOpt,
    ExecutorOpt,
    FutureInputsOpt,
    GapOpt,
    InputsOpt,
    JobsOpt,
    KOpt,
    LMaxOpt,
    LogsArg,
    LOpt,
    LRuleOpt,
    MapFileOpt,
    MapOpt,
    MaxAgeOpt,
    NOpt,
    OutputsOpt,
    ProcedureOpt,
    RateOpt,
    SchedulerOpt,
    StampOpt,
    ThresholdOpt,
    WindowsOpt,
    mapping_from,
    search_options,
)
from ._output import Col, FormatOpt, JsonFlag, RowWriter, note, output_format, table
from ._progress import progress_callback, reading_bar

if TYPE_CHECKING:
    from ..ident.model import Model
    from ..jobs.pipeline import LogResult


def _fmt(x: Any) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return f"{x:.4g}"


SEARCH_COLUMNS = (
    Col("l", "l", fmt=lambda v: "" if v is None else str(v)),
    Col("k", "k", fmt=lambda v: "" if v is None else str(v)),
    Col("n", "n"),
    Col("log_det_R", "log|R|", fmt=_fmt),
    Col("aic", "AIC", fmt=_fmt),
    Col("windows_text", "windows", right=False),
    Col("selected", "", right=False, fmt=lambda v: "*" if v else ""),
)


def search_rows(model: Model, log: str) -> list[dict[str, Any]]:
    """The search table of one agent as rows (the paper's Tables 1-2), in search order."""
    return [
        {
            "log": log,
            "agent": model.agent,
            "l": row.l,
            "k": row.k,
            "n": row.n,
            "log_det_R": row.log_det_R,
            "aic": row.aic,
            "n_windows": row.n_windows,
            "windows": row.windows,
            "selected": bool(row.selected),
        }
        for row in model.search
    ]


def render_model(model: Model, log: str) -> None:
    """Print one agent's search table (the paper's Tables 1-2) and its selection."""
    rows = search_rows(model, log)
    shown, sections, last_l = [], [], None
    for i, row in enumerate(rows):
        if last_l is not None and row["l"] < last_l:
            # The search is over; what follows is the chosen l refitted on all its windows.
            sections.append(i)
        same = row["l"] == last_l
        text = " ".join(str(v) for v in (row["n_windows"], row["windows"]) if v is not None)
        shown.append(
            {
                **row,
                "l": None if same else row["l"],
                "k": None if same else row["k"],
                "windows_text": text,
            }
        )
        last_l = row["l"]
    table(
        shown,
        SEARCH_COLUMNS,
        title=f"{log}: {model.agent}  (m={model.m}, p={model.p})",
        sections=sections,
    )
    note(
        f"selected l={model.l} n={model.n} n/p={model.n_over_p:.3g} "
        f"log|R|={_fmt(model.log_det_R)} on {model.n_samples} windows "
        f"({model.skipped_windows} skipped for NaN)"
    )
    for text in model.notes:
        note(f"  {text}", dim=True)


def _emit(outcome: Outcome[LogResult], form: str, rows_out: RowWriter | None) -> bool:
    """Print one log's results; return whether everything in it succeeded."""
    as_json = form == "json"
    if outcome.error is not None or outcome.value is None:
        error_line(outcome_error(outcome.item, outcome.error, outcome.error_type), outcome.trace)
        if as_json:
            typer.echo(json.dumps({"log": outcome.item, "agent": None, "error": outcome.error}))
        return False
    ok = True
    for res in outcome.value.agents:
        if res.error is not None:
            ok = False
            error_line(res.error, res.trace)
            if as_json:
                typer.echo(
                    json.dumps({"log": outcome.item, "agent": res.agent, "error": res.error})
                )
            continue
        assert res.model is not None
        for warning in res.model.warnings:
            warning_line(f"{outcome.item}: agent {res.agent!r}: {warning}")
        if as_json:
            from .. import io

            line = {"log": outcome.item, **io.model_to_dict(res.model)}
            if res.path is not None:
                line["model_file"] = res.path
            typer.echo(json.dumps(line))
        elif rows_out is not None:
            rows_out.write(search_rows(res.model, outcome.item))
        else:
            render_model(res.model, outcome.item)
    return ok


def _split_one(
    path: str, parts: int, kw: dict[str, Any], executor: Any, scheduler: str | None, jobs: int
) -> Outcome[LogResult]:
    """Identify one log by row ranges; its failure becomes its outcome."""
    from ..errors import CvatoolError
    from ..jobs.split import identify_split

    try:
        value = identify_split(
            path, parts, columns=kw["columns"], agents=kw["agents"], options=kw["options"],
            executor=executor, scheduler=scheduler, jobs=jobs, out_dir=kw["out_dir"],
            mapping=kw["mapping"],
        )  # fmt: skip
    except CvatoolError as err:
        return Outcome(path, error=str(err), error_type=type(err).__name__)
    return Outcome(path, value=value)


@app.command()
def identify(
    logs: LogsArg,
    agent: AgentOpt = None,
    inputs: InputsOpt = None,
    outputs: OutputsOpt = None,
    l_max: LMaxOpt = 6,
    k: KOpt = None,
    l: LOpt = None,
    n: NOpt = None,
    procedure: ProcedureOpt = "paper",
    l_rule: LRuleOpt = "smallest-sufficient",
    threshold: ThresholdOpt = 0.0,
    windows: WindowsOpt = "paired",
    future_inputs: FutureInputsOpt = "project",
    out_dir: Annotated[
        Path | None,
        typer.Option(
            "-o",
            "--out-dir",
            metavar="DIR",
            help="Write DIR/<agent>.json per agent (DIR/<log>/<agent>.json for several logs).",
        ),
    ] = None,
    fmt: FormatOpt = None,
    as_json: JsonFlag = False,
    jobs: JobsOpt = DEFAULT_JOBS,
    executor: ExecutorOpt = "process",
    scheduler: SchedulerOpt = None,
    split: Annotated[
        int | None,
        typer.Option(
            "--split",
            min=1,
            metavar="PARTS",
            help="Cut each log into PARTS row ranges accumulated by the workers, then merged "
            "(for a log too big for one machine; equal to one pass).",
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
    """Identify each agent of each log with CVA and AIC (paper Eqs. 1-7).

    For every agent (the y.AGENT.* columns) the past horizon l and the state
    order n are searched as in the paper's procedure; the selected model
    Theta = (A, B, C, D), its noise covariance, the state estimator and the
    whole search table go to DIR/<agent>.json with -o, or to stdout as JSON
    lines with --json (csv and tsv: the search tables' rows).  One bad log or
    agent never stops the others; the exit code is 1 when any failed.  A ROS
    bag or foreign MCAP is read through --map (see inspect --fields).
    """
    mapping = mapping_from(maps, map_file, stamp=stamp, rate=rate, clock=clock,
                           max_age=max_age, gap=gap)  # fmt: skip
    form = output_format(fmt, as_json)
    rows_out = RowWriter(form) if form in ("csv", "tsv") else None
    with reported_errors():
        options = search_options(
            l_max=l_max, k=k, l=l, n=n, procedure=procedure, l_rule=l_rule,
            threshold=threshold, windows=windows, future_inputs=future_inputs,
        )  # fmt: skip
        from .. import io
        from ..jobs.pipeline import identify_path

        paths = expand_paths(logs)
        job = functools.partial(
            identify_path,
            columns=io.column_globs(inputs=inputs, agent=agent, outputs=outputs),
            agents=agent or None,
            options=options,
            out_dir=out_dir,
            nested=len(paths) > 1,
            mapping=mapping,
        )
        all_ok = True
        if split is not None:
            for path in paths:
                outcome = _split_one(path, split, job.keywords, executor, scheduler, jobs)
                all_ok &= _emit(outcome, form, rows_out)
            paths = []
        with progress_callback(len(paths)) as tick, reading_bar(len(paths) == 1):
            for outcome in run_ordered(
                job, paths, jobs=jobs, executor=executor, scheduler=scheduler, on_done=tick
            ):
                all_ok &= _emit(outcome, form, rows_out)
    if not all_ok:
        raise typer.Exit(1)

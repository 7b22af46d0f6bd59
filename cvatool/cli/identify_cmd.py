"""``cvatool identify LOG...``: CVA with the paper's l/n search, per agent, per log."""

from __future__ import annotations

import functools
import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from ..jobs.batch import Outcome, expand_paths, run_ordered
from ._app import app, error_line, outcome_error, reported_errors, stdout_console
from ._options import (
    DEFAULT_JOBS,
    AgentOpt,
    ClockOpt,
    ExecutorOpt,
    FutureInputsOpt,
    GapOpt,
    InputsOpt,
    JobsOpt,
    JsonOpt,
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
from ._progress import progress_callback

if TYPE_CHECKING:
    from ..ident.model import Model
    from ..jobs.pipeline import LogResult


def _fmt(x: Any) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return f"{x:.4g}"


def render_model(model: Model, log: str) -> None:
    """Print one agent's search table (the paper's Tables 1-2) and its selection."""
    console = stdout_console()
    from rich.table import Table

    table = Table(
        title=f"{log}: {model.agent}  (m={model.m}, p={model.p})", title_justify="left"
    )
    for name in ("l", "k", "n", "log|R|", "AIC", "windows", ""):
        table.add_column(name, justify="right" if name not in ("windows", "") else "left")
    last_l = None
    for row in model.search:
        if last_l is not None and row.l < last_l:
            # The search is over; what follows is the chosen l refitted on all its windows.
            table.add_section()
        table.add_row(
            str(row.l) if row.l != last_l else "",
            str(row.k) if row.l != last_l else "",
            str(row.n),
            _fmt(row.log_det_R),
            _fmt(row.aic),
            " ".join(str(v) for v in (row.n_windows, row.windows) if v is not None),
            "*" if row.selected else "",
        )
        last_l = row.l
    console.print(table)
    console.print(
        f"selected l={model.l} n={model.n} n/p={model.n_over_p:.3g} "
        f"log|R|={_fmt(model.log_det_R)} on {model.n_samples} windows "
        f"({model.skipped_windows} skipped for NaN)"
    )
    for note in model.notes:
        console.print(f"  {note}", style="dim")


def _emit(outcome: Outcome[LogResult], as_json: bool) -> bool:
    """Print one log's results; return whether everything in it succeeded."""
    if outcome.error is not None or outcome.value is None:
        error_line(outcome_error(outcome.item, outcome.error, outcome.error_type))
        if as_json:
            typer.echo(json.dumps({"log": outcome.item, "agent": None, "error": outcome.error}))
        return False
    ok = True
    for res in outcome.value.agents:
        if res.error is not None:
            ok = False
            error_line(res.error)
            if as_json:
                typer.echo(
                    json.dumps({"log": outcome.item, "agent": res.agent, "error": res.error})
                )
            continue
        assert res.model is not None
        if as_json:
            from .. import io

            line = {"log": outcome.item, **io.model_to_dict(res.model)}
            if res.path is not None:
                line["model_file"] = res.path
            typer.echo(json.dumps(line))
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
    as_json: JsonOpt = False,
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
    lines with --json.  One bad log or agent never stops the others; the exit
    code is 1 when any failed.  A ROS bag or foreign MCAP is read through
    --map (see inspect --fields).
    """
    mapping = mapping_from(maps, map_file, stamp=stamp, rate=rate, clock=clock,
                           max_age=max_age, gap=gap)  # fmt: skip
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
                all_ok &= _emit(outcome, as_json)
            paths = []
        with progress_callback(len(paths)) as tick:
            for outcome in run_ordered(
                job, paths, jobs=jobs, executor=executor, scheduler=scheduler, on_done=tick
            ):
                all_ok &= _emit(outcome, as_json)
    if not all_ok:
        raise typer.Exit(1)

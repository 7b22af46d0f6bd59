"""`cvatool classify`: place identified agents in the space (n/p, l) and name their class."""

from __future__ import annotations

import functools
import math
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from ..classify.prototypes import MOVER_THRESHOLD_DB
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
from ._output import Col, FormatOpt, JsonFlag, cell, output_format, table, write_rows
from ._progress import reading_bar

if TYPE_CHECKING:
    from ..jobs.batch import Outcome
    from ..jobs.pipeline import LogResult

TABLE_FORMATS = (".csv", ".parquet", ".pq", ".jsonl")
DEFAULT_PLOT_NAME = "classification.png"


CLASS_COLUMNS = (
    Col("agent", "agent", right=False),
    Col("l", "l"),
    Col("n", "n"),
    Col("p", "p"),
    Col("n_over_p", "n/p", fmt=lambda v: cell(v, 3)),
    Col("class", "class", right=False),
    Col("mover", "mover", right=False, fmt=lambda v: v or ""),
    Col("log_det_R", "log|R|", fmt=lambda v: cell(v, 3)),
    Col("predictability", "pred dB", fmt=lambda v: "-" if v is None else f"{v:.1f}"),
)
ERROR_COLUMNS = (
    Col("feature", "feature", right=False),
    Col("rms", "RMS error (y units)", fmt=lambda v: cell(v, 3)),
)


def _show_table(rows: list[dict[str, Any]], origins: list[str]) -> None:
    """One table per log the agents come from, then their per-feature errors."""
    groups: dict[str, list[dict[str, Any]]] = {}
    for r, origin in zip(rows, origins, strict=True):
        groups.setdefault(origin, []).append(r)
    for origin, group in groups.items():
        table(group, CLASS_COLUMNS, title=f"Classification in (n/p, l): {origin}")
        errors = [
            {"feature": k.removeprefix("prediction_error."), "rms": v}
            for r in group
            for k, v in r.items()
            if k.startswith("prediction_error.")
        ]
        if errors:
            table(errors, ERROR_COLUMNS)


def _show_bootstrap(rows: list[dict[str, Any]], summaries: dict[int, Any]) -> None:
    """Per agent: the share of resamples in each class and the spread of (l, n)."""
    first = rows[next(iter(summaries))]
    headers = (
        ("agent", "agent"),
        ("eps", "eps"),
        ("stat", "stat."),
        ("pass", "pass."),
        ("act", "act."),
        ("fail", "fail"),
        ("l", "l"),
        ("n", "n"),
        ("mode", "l,n most"),
    )

    def pct(v: float) -> str:
        return f"{100 * v:.0f}%"

    def spread(mean: float, sd: float) -> str:
        if mean != mean:  # NaN: no replicate succeeded
            return "-"
        return f"{mean:.1f}" + ("" if sd != sd else f"±{sd:.1f}")  # NaN sd: one replicate

    shown = []
    for i, sm in summaries.items():
        r = rows[i]
        mode = "-" if sm.mode is None else f"{sm.mode[0]},{sm.mode[1]} {pct(sm.mode_share)}"
        shown.append(
            {
                "agent": r["agent"],
                "eps": str(r["bootstrap.episodes"]),
                "stat": pct(sm.shares["stationary"]),
                "pass": pct(sm.shares["passive"]),
                "act": pct(sm.shares["active"]),
                "fail": pct(sm.failed / sm.replicates),
                "l": spread(sm.l_mean, sm.l_sd),
                "n": spread(sm.n_mean, sm.n_sd),
                "mode": mode,
            }
        )
    table(
        shown,
        [Col(k, h, right=k != "agent") for k, h in headers],
        title=f"Bootstrap: {first['bootstrap.replicates']} resamples of the episodes",
    )


def _parse_scale(text: str) -> tuple[float, float]:
    """``"SX,SY"`` as two positive finite numbers (usage error otherwise)."""
    try:
        sx, sy = (float(v) for v in text.split(","))
    except ValueError:
        raise typer.BadParameter(f"{text!r}: expected SX,SY", param_hint="'--scale'") from None
    if not (0 < sx < math.inf and 0 < sy < math.inf):
        raise typer.BadParameter(f"{text!r}: both must be positive", param_hint="'--scale'")
    return sx, sy


def _labelled(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Rows with a plot ``label``: the agent, plus its source's name when agents repeat."""
    names = [r["agent"] for r in rows]
    out = []
    for r in rows:
        label = r["agent"]
        if names.count(label) > 1 and "source" in r:
            label = f"{label} ({Path(r['source']).stem})"
        out.append({**r, "label": label})
    return out


class _BootstrapJob:
    """Picklable work for the batch runner: log ``i`` (an item ``"i"``) with its own seed.

    Log ``i`` of the command (from 0) resamples with ``SeedSequence(seed, spawn_key=(i,))``.
    """

    def __init__(self, logs: list[str], replicates: int, seed: int, kw: dict[str, Any]) -> None:
        self.logs, self.replicates, self.seed, self.kw = logs, replicates, seed, kw

    def __call__(self, item: str) -> Any:
        import numpy as np

        from ..jobs.pipeline import bootstrap_path

        i = int(item)
        seq = np.random.SeedSequence(self.seed, spawn_key=(i,))
        return bootstrap_path(self.logs[i], replicates=self.replicates, seed=seq, **self.kw)


def _bootstrap_fields(
    res: Any, agent: str, classify_kw: dict[str, Any]
) -> tuple[dict[str, Any], Any]:
    """The ``bootstrap.*`` fields of one agent of a :class:`BootstrapResult`, and its summary."""
    from ..classify.bootstrap import summarize_bootstrap

    boot = res.bootstrap
    summary = summarize_bootstrap(
        boot.agents[agent],
        classify_kw["prototypes"],
        scale=classify_kw["scale"],
        mover_threshold_db=classify_kw["mover_threshold_db"],
    )
    fields = summary.fields()
    fields.update(
        {
            "bootstrap.episodes": int(boot.episodes.shape[0]),
            "bootstrap.seed_entropy": boot.entropy,
            "bootstrap.seed_spawn_key": ",".join(str(k) for k in boot.spawn_key),
        }
    )
    return fields, summary


def _rows_from_inputs(
    inputs: list[str],
    classify_kw: dict[str, Any],
    identify_kw: dict[str, Any],
    batch_kw: dict[str, Any],
    bootstrap: tuple[int, int] | None = None,
    origins: list[str] | None = None,
) -> tuple[list[dict[str, Any]], list[tuple[str, str, str | None]], dict[int, Any]]:
    """Classification rows of model files and logs (in argument order), the failures, the clouds.

    ``origins``, when given, receives for each row the log its agent was
    identified from (a model file's recorded source, or the log itself).

    Logs are identified through the batch runner (``--jobs``, ``--executor``);
    a failure is ``(item, message, traceback text)`` and never stops the other items.  With
    ``bootstrap = (B, seed)`` each log's episodes are also resampled B times:
    the rows get ``bootstrap.*`` fields and the third value maps each row's
    index to its :class:`~cvatool.classify.bootstrap.BootstrapSummary`.
    """
    from .. import classify as cl
    from .. import io
    from ..errors import CvatoolError
    from ..jobs.batch import expand_paths, format_trace, run_ordered
    from ..jobs.pipeline import identify_path

    paths = expand_paths(inputs)
    logs = [p for p in paths if not p.lower().endswith(".json")]
    summaries: dict[int, Any] = {}
    outcomes: Iterator[Outcome[Any]]
    if bootstrap is None:
        outcomes = iter(
            run_ordered(functools.partial(identify_path, **identify_kw), logs, **batch_kw)
        )
    else:
        job = _BootstrapJob(logs, bootstrap[0], bootstrap[1], identify_kw)
        outcomes = iter(run_ordered(job, [str(i) for i in range(len(logs))], **batch_kw))
    rows: list[dict[str, Any]] = []
    failed: list[tuple[str, str, str | None]] = []
    for path in paths:
        if path.lower().endswith(".json"):
            try:
                model = io.read_model(path)
            except CvatoolError as err:
                failed.append((path, str(err), format_trace(err)))
                continue
            rows.append({"log": path, **cl.classify_model(model, source=path, **classify_kw)})
            if origins is not None:
                origins.append(model.source or path)
            continue
        outcome = next(outcomes)
        if outcome.value is None:
            failed.append(
                (path, outcome_error(path, outcome.error, outcome.error_type), outcome.trace)
            )
            continue
        log_result: LogResult = outcome.value if bootstrap is None else outcome.value.log
        for res in log_result.agents:
            if res.error is not None or res.model is None:
                failed.append(
                    (path, res.error or f"{path}: {res.agent}: not identified", res.trace)
                )
                continue
            for warning in res.model.warnings:
                warning_line(f"{path}: agent {res.agent!r}: {warning}")
            row = {"log": path, **cl.classify_model(res.model, source=path, **classify_kw)}
            if bootstrap is not None:
                fields, summaries[len(rows)] = _bootstrap_fields(
                    outcome.value, res.agent, classify_kw
                )
                row.update(fields)
            rows.append(row)
            if origins is not None:
                origins.append(path)
    return rows, failed, summaries


@app.command("classify")
def classify_command(
    inputs: Annotated[
        list[str],
        typer.Argument(
            metavar="MODEL.json|LOG",
            help="Model files (.json, from `cvatool identify`), or logs (globs, - for stdin) "
            "to identify first.",
            show_default=False,
        ),
    ],
    prototypes: Annotated[
        Path | None,
        typer.Option(
            "--prototypes",
            metavar="FILE",
            help="Labelled points replacing the paper's: CSV (name,class,n_over_p,l) or JSON list.",
        ),
    ] = None,
    scale: Annotated[
        str,
        typer.Option(
            "--scale",
            metavar="SX,SY",
            help="Divide n/p by SX and l by SY in the distance to the prototypes.",
        ),
    ] = "1,1",
    mover_threshold: Annotated[
        float,
        typer.Option(
            "--mover-threshold",
            metavar="DB",
            help="Predictability (dB) at or above which an active agent is a predictable mover.",
        ),
    ] = MOVER_THRESHOLD_DB,
    fmt: FormatOpt = None,
    json_lines: JsonFlag = False,
    output: Annotated[
        Path | None,
        typer.Option(
            "-o",
            "--output",
            metavar="FILE",
            help="Write the rows to FILE: .csv, .parquet or .jsonl (by extension).",
        ),
    ] = None,
    plot: Annotated[
        bool,
        typer.Option(
            "--plot",
            help=f"Draw the classification space to {DEFAULT_PLOT_NAME} beside -o "
            "(or in the current folder).",
        ),
    ] = False,
    plot_file: Annotated[
        Path | None,
        typer.Option(
            "--plot-file",
            metavar="FILE",
            help="Draw the classification space to FILE (.png, .svg or .pdf); implies --plot.",
        ),
    ] = None,
    agent: AgentOpt = None,
    input_globs: InputsOpt = None,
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
    bootstrap: Annotated[
        int,
        typer.Option(
            "--bootstrap",
            metavar="B",
            min=0,
            help="Also resample each log's episodes B times and report, per agent, the share of "
            "resamples in each class and the spread of (l, n); 0 = off. Logs only.",
        ),
    ] = 0,
    seed: Annotated[
        int,
        typer.Option(
            "--seed",
            min=0,
            help="Seed of the resampling (--bootstrap): log i of the command (from 0) uses "
            "SeedSequence(SEED, spawn_key=(i,)).",
        ),
    ] = 0,
    jobs: JobsOpt = DEFAULT_JOBS,
    executor: ExecutorOpt = "process",
    scheduler: SchedulerOpt = None,
    maps: MapOpt = None,
    map_file: MapFileOpt = None,
    stamp: StampOpt = None,
    rate: RateOpt = None,
    clock: ClockOpt = None,
    max_age: MaxAgeOpt = None,
    gap: GapOpt = None,
) -> None:
    """Classify agents as stationary, passive or active by their model's (n/p, l).

    Each agent gets the class of the nearest prototype (Euclidean distance in
    the plane x = n/p, y = l, each axis divided by --scale); the default
    prototypes are the paper's points
    (goal and line (0.5, 1), stationary opponent (0.75, 1), ball (2, 2),
    moving opponent (1.5, 3)).  A tie goes to the simpler class.  Within
    active, `mover` says whether its one-step prediction is good
    (predictability = mean over features of 10 log10(variance / error
    variance) at or above --mover-threshold).  A LOG (anything not ending in
    .json) is identified first, with the same options as `cvatool identify`.
    --format json, csv or tsv prints one row per agent instead of the tables.
    """
    from .. import classify as cl
    from .. import io
    from ..classify.plot import PLOT_FORMATS

    if output is not None and output.suffix.lower() not in TABLE_FORMATS:
        raise typer.BadParameter(
            f"{output}: output must be .csv, .parquet or .jsonl", param_hint="'-o'"
        )
    if plot_file is not None and plot_file.suffix.lower() not in PLOT_FORMATS:
        raise typer.BadParameter(
            f"{plot_file}: plot must be .png, .svg or .pdf", param_hint="'--plot-file'"
        )
    form = output_format(fmt, json_lines)
    scales = _parse_scale(scale)
    if bootstrap:
        from ..jobs.batch import expand_paths

        models = [p for p in expand_paths(inputs) if p.lower().endswith(".json")]
        if models:
            raise typer.BadParameter(
                f"{models[0]}: a model file has no episodes to resample; give the log it was "
                "identified from",
                param_hint="'--bootstrap'",
            )
    plot_path: Path | None = plot_file
    if plot and plot_path is None:
        plot_path = (output.parent if output is not None else Path()) / DEFAULT_PLOT_NAME

    options = search_options(
        l_max=l_max, k=k, l=l, n=n, procedure=procedure, l_rule=l_rule,
        threshold=threshold, windows=windows, future_inputs=future_inputs,
    )  # fmt: skip
    globs = io.column_globs(inputs=input_globs, agent=agent, outputs=outputs)
    mapping = mapping_from(maps, map_file, stamp=stamp, rate=rate, clock=clock,
                           max_age=max_age, gap=gap)  # fmt: skip
    identify_kw = {"columns": globs, "agents": agent, "options": options, "mapping": mapping}
    with reported_errors():
        protos = cl.load_prototypes(prototypes) if prototypes else cl.DEFAULT_PROTOTYPES
        kw = {"prototypes": protos, "mover_threshold_db": mover_threshold, "scale": scales}
        batch_kw = {"jobs": jobs, "executor": executor, "scheduler": scheduler}
        origins: list[str] = []
        with reading_bar(len(inputs) == 1):
            rows, failed, summaries = _rows_from_inputs(
                inputs, kw, identify_kw, batch_kw, (bootstrap, seed) if bootstrap else None, origins
            )
        for _, problem, trace in failed:
            error_line(problem, trace)
        if not rows and failed:
            raise typer.Exit(1)
        if output is not None:
            import pandas as pd

            cio = io

            cio.write_table(pd.DataFrame(rows), output)
        if plot_path is not None:
            from ..classify.plot import plot_classification

            labelled = _labelled(rows)
            clouds = [(labelled[i]["label"], summary) for i, summary in summaries.items()]
            plot_classification(labelled, plot_path, protos, scale=scales, clouds=clouds or None)

    if form == "json":
        write_rows(form, [*rows, *({"log": item, "error": problem} for item, problem, _ in failed)])
    elif form in ("csv", "tsv"):
        write_rows(form, rows)
    else:
        _show_table(rows, origins)
        if summaries:
            _show_bootstrap(rows, summaries)
    if failed:
        raise typer.Exit(1)

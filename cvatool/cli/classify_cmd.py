"""`cvatool classify`: place identified agents in the space (n/p, l) and name their class."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any

import typer

from ..classify.prototypes import MOVER_THRESHOLD_DB
from ._app import app, error_line, reported_errors
from ._classify_rows import rows_from_inputs, show_bootstrap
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
            rows, failed, summaries = rows_from_inputs(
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
            show_bootstrap(rows, summaries)
    if failed:
        raise typer.Exit(1)

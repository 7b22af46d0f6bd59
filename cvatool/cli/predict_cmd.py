"""``cvatool predict MODEL LOG``: one-step predictions and errors of a model over a log."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from ..errors import LogError
from ._app import app, reported_errors
from ._options import (
    ClockOpt,
    GapOpt,
    MapFileOpt,
    MapOpt,
    MaxAgeOpt,
    RateOpt,
    StampOpt,
    mapping_from,
)
from ._output import Col, FormatOpt, JsonFlag, RowWriter, cell, output_format, table
from ._progress import reading_bar

if TYPE_CHECKING:
    from ..ident.model import Model
    from ..io.mapping import Mapping


@app.command()
def predict(
    model_file: Annotated[
        Path, typer.Argument(metavar="MODEL", help="A model file from `cvatool identify -o`.")
    ],
    logs: Annotated[
        list[str],
        typer.Argument(
            metavar="LOG...", help="Logs to predict (globs, or - for stdin); -o/--plot take one."
        ),
    ],
    output: Annotated[
        Path | None,
        typer.Option(
            "-o",
            "--output",
            metavar="FILE",
            help="Write y, pred and err columns per step (.parquet, .csv or .jsonl), or "
            "topics /obs, /pred and /err per agent for Foxglove's Plot panel (.mcap).",
        ),
    ] = None,
    plot: Annotated[
        Path | None,
        typer.Option(
            "--plot", metavar="FILE", help="Draw predictions and errors (.png/.svg/.pdf)."
        ),
    ] = None,
    fmt: FormatOpt = None,
    as_json: JsonFlag = False,
    maps: MapOpt = None,
    map_file: MapFileOpt = None,
    stamp: StampOpt = None,
    rate: RateOpt = None,
    clock: ClockOpt = None,
    max_age: MaxAgeOpt = None,
    gap: GapOpt = None,
) -> None:
    """Predict each step of each LOG one step ahead with MODEL and report the errors.

    Prints, per feature, the number of predicted steps, the RMS one-step
    error (pixels, for the sim), the feature's own standard deviation and
    the ratio error variance / variance; --format json, csv or tsv prints
    them as rows (log, agent, feature, steps, rms, std, ratio).  A ROS bag
    or foreign MCAP is read through --map (see inspect --fields).
    """
    from .. import io
    from ..ident.predict_plot import PLOT_SUFFIXES
    from ..jobs.batch import expand_paths

    mapping = mapping_from(maps, map_file, stamp=stamp, rate=rate, clock=clock,
                           max_age=max_age, gap=gap)  # fmt: skip
    form = output_format(fmt, as_json)
    rows_out = None if form == "table" else RowWriter(form, FEATURE_KEYS)
    paths = expand_paths(logs)
    if len(paths) > 1 and (output is not None or plot is not None):
        raise typer.BadParameter("-o and --plot take one log", param_hint="LOG...")
    with reported_errors():
        if plot is not None and plot.suffix.lower() not in PLOT_SUFFIXES:
            raise LogError(plot, "unknown plot extension (use .png, .svg or .pdf)")
        if output is not None and output.suffix.lower() not in PREDICTION_SUFFIXES:
            raise LogError(
                output,
                f"unknown prediction extension {output.suffix or '(none)'!r} "
                "(use .parquet, .csv, .jsonl or .mcap)",
            )
        model = io.read_model(model_file)
    failed = False
    for log in paths:
        try:
            with reported_errors(), reading_bar():
                _predict_one(model, log, output, plot, rows_out, mapping)
        except typer.Exit:
            failed = True
    if failed:
        raise typer.Exit(1)


PREDICTION_SUFFIXES = (".parquet", ".pq", ".csv", ".jsonl", ".mcap")
"""What ``predict -o`` writes: a table (:func:`cvatool.io.write_table`) or an MCAP for Foxglove."""
FEATURE_KEYS = ("log", "agent", "feature", "steps", "rms", "std", "ratio")
FEATURE_COLUMNS = (
    Col("feature", "feature", right=False),
    Col("steps", "steps"),
    Col("rms", "RMS error"),
    Col("std", "std"),
    Col("ratio", "err var/var", fmt=lambda v: cell(v, 3)),
)


def _predict_one(
    model: Model,
    log: str,
    output: Path | None,
    plot: Path | None,
    rows_out: RowWriter | None,
    mapping: Mapping | None = None,
) -> None:
    """Predict one log, write what was asked, print the error summary."""
    from .. import io
    from ..ident.predict import prediction_table, summarize_errors

    data = io.read_log(log, columns=[*model.inputs, *model.outputs], mapping=mapping)
    table_ = prediction_table(model, data)
    if output is not None:
        meta = {"cvatool.predict.model": str(model.file), "cvatool.predict.log": log}
        if output.suffix.lower() == ".mcap":
            from ..io.predictions import prediction_log

            pred_log, channels = prediction_log(table_, output, meta)
            io.write_log(pred_log, output, extra_channels=channels)
        else:
            io.write_table(table_, output, meta)
    if plot is not None:
        from ..ident.predict_plot import prediction_figure

        io.save_figure(prediction_figure(table_, list(model.outputs)), plot)
    rows = [
        {
            "log": log,
            "agent": model.agent,
            "feature": e.feature,
            "steps": e.predicted,
            "rms": e.rms,
            "std": e.variance**0.5,
            "ratio": e.ratio,
        }
        for e in summarize_errors(model, table_)
    ]
    if rows_out is not None:
        rows_out.write(rows)
        return
    table(
        rows,
        FEATURE_COLUMNS,
        title=f"{log}: {model.agent}, one-step prediction (l={model.l}, n={model.n})",
    )

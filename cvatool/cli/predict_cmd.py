"""``cvatool predict MODEL LOG``: one-step predictions and errors of a model over a log."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from ..errors import LogError
from ._app import app, reported_errors, stdout_console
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
            help="Write y, pred and err columns per step (.parquet, .csv or .jsonl).",
        ),
    ] = None,
    plot: Annotated[
        Path | None,
        typer.Option(
            "--plot", metavar="FILE", help="Draw predictions and errors (.png/.svg/.pdf)."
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
    """Predict each step of each LOG one step ahead with MODEL and report the errors.

    Prints the RMS one-step error of each feature (pixels, for the sim), its
    own standard deviation and the number of predicted steps.  A ROS bag or
    foreign MCAP is read through --map (see inspect --fields).
    """
    from .. import io
    from ..ident.predict_plot import PLOT_SUFFIXES
    from ..jobs.batch import expand_paths

    mapping = mapping_from(maps, map_file, stamp=stamp, rate=rate, clock=clock,
                           max_age=max_age, gap=gap)  # fmt: skip
    paths = expand_paths(logs)
    if len(paths) > 1 and (output is not None or plot is not None):
        raise typer.BadParameter("-o and --plot take one log", param_hint="LOG...")
    with reported_errors():
        if plot is not None and plot.suffix.lower() not in PLOT_SUFFIXES:
            raise LogError(plot, "unknown plot extension (use .png, .svg or .pdf)")
        model = io.read_model(model_file)
    failed = False
    for log in paths:
        try:
            with reported_errors():
                _predict_one(model, log, output, plot, mapping)
        except typer.Exit:
            failed = True
    if failed:
        raise typer.Exit(1)


def _predict_one(model: Model, log: str, output: Path | None, plot: Path | None,
                 mapping: Mapping | None = None) -> None:
    """Predict one log, write what was asked, print the error summary."""
    from .. import io
    from ..ident.predict import prediction_table, summarize_errors

    data = io.read_log(log, columns=[*model.inputs, *model.outputs], mapping=mapping)
    table = prediction_table(model, data)
    if output is not None:
        io.write_table(table, output)
    if plot is not None:
        from ..ident.predict_plot import prediction_figure

        io.save_figure(prediction_figure(table, list(model.outputs)), plot)
    errors = summarize_errors(model, table)
    from rich.table import Table

    view = Table(title=f"{model.agent}: one-step prediction (l={model.l}, n={model.n}) on {log}")
    for name in ("feature", "predicted steps", "RMS error", "std of feature", "error var / var"):
        view.add_column(name, justify="left" if name == "feature" else "right")
    for e in errors:
        view.add_row(
            e.feature, str(e.predicted), f"{e.rms:.4g}", f"{e.variance**0.5:.4g}", f"{e.ratio:.3g}"
        )
    stdout_console().print(view)

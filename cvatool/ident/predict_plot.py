"""Plot one-step predictions and their errors over time (the paper's Figs. 5, 6, 12)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    import pandas as pd

PLOT_SUFFIXES = (".png", ".svg", ".pdf")


def prediction_figure(table: pd.DataFrame, outputs: list[str]) -> Any:
    """A figure of each output with its prediction (left) and the error (right).

    ``table`` is :func:`cvatool.ident.predict.prediction_table`'s.  Returns a
    matplotlib Figure (saved with :func:`cvatool.io.save_figure`); matplotlib
    is imported here only, with the Agg backend.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.arange(len(table))
    fig, axes = plt.subplots(len(outputs), 2, figsize=(11, 2.2 * len(outputs)), squeeze=False)
    for row, col in enumerate(outputs):
        tail = col[2:]
        ax, ax_err = axes[row]
        ax.plot(t, table[col], lw=0.8, label="observed")
        ax.plot(t, table[f"pred.{tail}"], lw=0.8, label="one-step prediction")
        ax.set_ylabel(col)
        ax_err.plot(t, table[f"err.{tail}"], lw=0.8, color="C3")
        ax_err.set_ylabel("error")
        if row == 0:
            ax.legend(loc="upper right", fontsize="small")
    for ax in axes[-1]:
        ax.set_xlabel("step")
    fig.tight_layout()
    return fig

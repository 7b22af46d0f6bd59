"""Plot one-step predictions and their errors over time (the paper's Figs. 5, 6, 12)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    import pandas as pd

PLOT_SUFFIXES = (".png", ".svg", ".pdf")


def time_axis(
    timestamp: NDArray[np.int64] | None,
    episode: NDArray[np.int64] | None = None,
    rows: int | None = None,
) -> tuple[NDArray[np.float64], str]:
    """A plot's time axis for a log's rows: seconds when it has timestamps, else steps.

    Parameters
    ----------
    timestamp : ndarray of int64 (ns), or None
        The log's ``timestamp`` column.
    episode : ndarray of int64, optional
        The ``episode`` column; used when timestamps restart in each episode.
    rows : int, optional
        The number of rows (needed without timestamps).

    Returns
    -------
    values : ndarray of float64
        Seconds since the first row when the timestamps never go back (a
        simulator's log, a recording); when they restart in each episode, the
        episodes laid end to end (each starts one median step after the
        previous one ends).  Without timestamps, the row number.
    label : str
        The axis label: ``"time (s)"``, ``"time (s, episodes end to end)"`` or ``"step"``.

    Examples
    --------
    >>> time_axis(np.array([0, 200_000_000, 400_000_000]))[0].tolist()
    [0.0, 0.2, 0.4]
    >>> time_axis(np.array([0, 10**9, 0, 10**9]), np.array([0, 0, 1, 1]))[0].tolist()
    [0.0, 1.0, 2.0, 3.0]
    >>> time_axis(None, rows=2)
    (array([0., 1.]), 'step')
    """
    if timestamp is None or len(timestamp) == 0:
        n = rows if rows is not None else (0 if timestamp is None else len(timestamp))
        return np.arange(n, dtype=np.float64), "step"
    t = np.asarray(timestamp, dtype=np.int64)
    step = np.diff(t)
    if (step >= 0).all():
        return (t - t[0]) / 1e9, "time (s)"
    ep = np.zeros(len(t), np.int64) if episode is None else np.asarray(episode, np.int64)
    starts = np.flatnonzero(np.diff(ep, prepend=ep[0] - 1) != 0)
    within = step[np.diff(ep) == 0]
    dt = float(np.median(within[within > 0])) if (within > 0).any() else 1e9
    out = np.empty(len(t), dtype=np.float64)
    offset = 0.0
    for a, b in zip(starts, [*starts[1:], len(t)], strict=True):
        seg = (t[a:b] - t[a]).astype(np.float64)
        out[a:b] = offset + seg
        offset += float(seg.max()) + dt
    return out / 1e9, "time (s, episodes end to end)"


def prediction_figure(table: pd.DataFrame, outputs: list[str]) -> Any:
    """A figure of each output with its prediction (left) and the error (right).

    ``table`` is :func:`cvatool.ident.predict.prediction_table`'s; the time
    axis is :func:`time_axis`'s (seconds when the log has timestamps).
    Returns a matplotlib Figure (saved with :func:`cvatool.io.save_figure`);
    matplotlib is imported here only, with the Agg backend.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t, label = time_axis(
        table["timestamp"].to_numpy(np.int64) if "timestamp" in table.columns else None,
        table["episode"].to_numpy(np.int64) if "episode" in table.columns else None,
        rows=len(table),
    )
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
        ax.set_xlabel(label)
    fig.tight_layout()
    return fig

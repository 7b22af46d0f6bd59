"""Learning curves: the success rate over consecutive windows of episodes, with its interval.

Online learning records whether each episode succeeded, in the order the
episodes ended (:attr:`cvatool.rl.online.OnlineStats.history`); a log for
offline learning has its episodes' rewards and, usually, timestamps
(:func:`log_outcomes`).  :func:`success_curve` cuts such a sequence into
windows of equal size and gives each window's success rate with its Wilson
95 % interval (:func:`cvatool.rl.evaluate.wilson_interval`), placed at the
window's last episode: its number, or its end in seconds of log time.
:func:`curve_figure` draws it (matplotlib, imported when called).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .evaluate import wilson_interval

__all__ = ["Curve", "curve_figure", "log_outcomes", "logs_outcomes", "success_curve"]

WINDOWS = 50
"""Windows of a curve by default (fewer when there are fewer episodes)."""


@dataclass(frozen=True)
class Curve:
    """A success-rate curve.

    Attributes
    ----------
    x : ndarray
        Each window's position: its last episode's number (from 1) or end time.
    rate, low, high : ndarray
        Each window's success rate and its Wilson 95 % interval.
    window : int
        Episodes per window (the last window takes the remainder too).
    xlabel : str
        What ``x`` is.
    """

    x: NDArray[np.float64]
    rate: NDArray[np.float64]
    low: NDArray[np.float64]
    high: NDArray[np.float64]
    window: int
    xlabel: str


def success_curve(
    success: ArrayLike,
    x: ArrayLike | None = None,
    *,
    window: int | None = None,
    xlabel: str = "episode",
) -> Curve:
    """The success rate of consecutive windows of ``window`` episodes.

    Parameters
    ----------
    success : array of bool
        Per episode, in order, whether it succeeded.
    x : array of float, optional
        Per episode, its position (e.g. its end in seconds); default its number 1, 2, ...
    window : int, optional
        Episodes per window; default ``len(success) // 50`` (at least 1).  The
        episodes after the last whole window join it.
    xlabel : str

    Raises
    ------
    ValueError
        No episodes, a window below 1, or ``x`` of another length.

    Examples
    --------
    >>> c = success_curve([1, 0, 1, 1, 0, 0], window=2)
    >>> c.x.tolist(), c.rate.tolist()
    ([2.0, 4.0, 6.0], [0.5, 1.0, 0.0])
    """
    s = np.asarray(success, dtype=bool).reshape(-1)
    n = len(s)
    if n == 0:
        raise ValueError("no episodes to draw a learning curve of")
    pos = np.arange(1, n + 1, dtype=np.float64) if x is None else np.asarray(x, dtype=np.float64)
    if pos.shape != (n,):
        raise ValueError(f"{pos.size} positions for {n} episodes")
    w = max(1, n // WINDOWS) if window is None else int(window)
    if w < 1:
        raise ValueError(f"window {w}: needs at least 1 episode")
    count = max(1, n // w)
    ends = np.minimum(np.arange(1, count + 1) * w, n)
    ends[-1] = n  # the remainder joins the last window
    starts = np.r_[0, ends[:-1]]
    wins = np.add.reduceat(s.astype(np.int64), starts)
    sizes = ends - starts
    bounds = np.array([wilson_interval(int(k), int(m)) for k, m in zip(wins, sizes, strict=True)])
    return Curve(
        x=pos[ends - 1],
        rate=wins / sizes,
        low=bounds[:, 0],
        high=bounds[:, 1],
        window=w,
        xlabel=xlabel,
    )


def log_outcomes(table: Any) -> tuple[NDArray[np.bool_], NDArray[np.float64] | None]:
    """Per episode of a contract log, in order: success (a positive reward) and end time.

    ``table`` is a log's table (``episode``, ``reward`` and maybe ``timestamp``
    in ns).  The end time is in seconds from the log's first timestamp, or None
    without timestamps.

    Raises
    ------
    ValueError
        Without a ``reward`` column.
    """
    if "reward" not in table.columns:
        raise ValueError("the log has no reward column: no successes to draw")
    episode = np.asarray(table["episode"], dtype=np.int64)
    reward = np.nan_to_num(np.asarray(table["reward"], dtype=np.float64))
    # episodes in the order they start; each one's rows need not be contiguous
    ids, first = np.unique(episode, return_index=True)
    order = np.argsort(first, kind="stable")
    where = np.searchsorted(ids, episode)
    best = np.full(len(ids), -np.inf)
    np.maximum.at(best, where, reward)
    success = best[order] > 0
    if "timestamp" not in table.columns:
        return success, None
    t = np.asarray(table["timestamp"], dtype=np.float64)
    end = np.full(len(ids), -np.inf)
    np.maximum.at(end, where, t)
    return success, (end[order] - t.min()) / 1e9


def logs_outcomes(
    tables: Iterable[Any],
) -> tuple[NDArray[np.bool_], NDArray[np.float64] | None]:
    """:func:`log_outcomes` of several logs, one after the other.

    Each log's end times continue from the previous log's latest episode end,
    so the times increase over the whole sequence; None unless every log has
    timestamps.
    """
    success: list[NDArray[np.bool_]] = []
    ends: list[NDArray[np.float64] | None] = []
    offset = 0.0
    for table in tables:
        s, t = log_outcomes(table)
        success.append(s)
        ends.append(None if t is None else t + offset)
        if t is not None and len(t):
            offset += float(t.max())
    timed = [t for t in ends if t is not None]
    x = np.concatenate(timed) if len(timed) == len(ends) and timed else None
    return np.concatenate(success) if success else np.zeros(0, dtype=bool), x


def curve_figure(curve: Curve, title: str) -> Any:
    """A matplotlib figure of ``curve``: the rate per window and its 95 % band."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.0, 4.0))
    ax.fill_between(curve.x, 100 * curve.low, 100 * curve.high, alpha=0.25, label="95 % interval")
    ax.plot(curve.x, 100 * curve.rate, marker=".", label=f"success, windows of {curve.window}")
    ax.set_xlabel(curve.xlabel)
    ax.set_ylabel("success (%)")
    ax.set_ylim(0, 100)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(loc="best")
    fig.tight_layout()
    return fig

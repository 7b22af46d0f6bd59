"""How even a sequence of times is: rate, interval jitter, dropped ticks, and the warnings.

Used for a log's ``timestamp`` column, for each topic of a foreign log
(``inspect``), and for the grid the aligner builds.  Jitter is the absolute
deviation of each interval from the median interval (the nominal period);
a *dropped tick* is a period missing from an interval that spans several
(``round(interval / period) - 1`` of them).

Examples
--------
>>> t = (np.arange(11) * 20_000_000).astype(np.int64)
>>> timing_of(t).rate_hz
50.0
>>> cut = np.r_[t, t[-1] + 60_000_000]
>>> uneven_warnings("log.mcap", timing_of(cut))  # doctest: +NORMALIZE_WHITESPACE
['log.mcap: uneven timestamps: period 20 ms,
  jitter p99 36 ms (over 10 % of the period), 2 dropped ticks']
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

JITTER_WARN = 0.10
"""Warn when the p99 jitter exceeds this share of the period."""


@dataclass(frozen=True)
class Timing:
    """Figures of one sequence of times (ns).

    Attributes
    ----------
    count : int
        Times.
    first_ns, last_ns : int or None
        The earliest and latest.
    span_s : float
        Sum of the spans of the runs (episodes) in seconds.
    period_s : float or None
        Median interval.
    rate_hz : float or None
        Intervals per second over the span (as ``ros2 bag info`` counts).
    jitter_median_s, jitter_p99_s : float or None
        Median and 99th percentile of ``|interval - period|``.
    dropped : int
        Ticks missing from intervals of several periods.
    """

    count: int
    first_ns: int | None
    last_ns: int | None
    span_s: float
    period_s: float | None
    rate_hz: float | None
    jitter_median_s: float | None
    jitter_p99_s: float | None
    dropped: int

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {
            "count": self.count,
            "first_ns": self.first_ns,
            "last_ns": self.last_ns,
            "span_s": self.span_s,
            "period_s": self.period_s,
            "rate_hz": self.rate_hz,
            "jitter_median_s": self.jitter_median_s,
            "jitter_p99_s": self.jitter_p99_s,
            "dropped_ticks": self.dropped,
        }


def timing_of(times: np.ndarray, runs: np.ndarray | None = None) -> Timing:
    """The timing of sorted times (int64 ns); ``runs`` labels episodes (no interval across two).

    Parameters
    ----------
    times : ndarray of int64, shape (n,)
        In order within each run.
    runs : ndarray, shape (n,), optional
        Episode of each time (contiguous blocks).
    """
    times = np.asarray(times, dtype=np.int64)
    n = len(times)
    if n == 0:
        return Timing(0, None, None, 0.0, None, None, None, None, 0)
    d = np.diff(times)
    if runs is not None and n > 1:
        same = np.asarray(runs)[1:] == np.asarray(runs)[:-1]
        span = float(d[same].sum()) / 1e9
        d = d[same]
    else:
        span = float(times[-1] - times[0]) / 1e9
    return timing_of_intervals(d, n, int(times.min()), int(times.max()), span)


def timing_of_intervals(d: np.ndarray, count: int, first: int, last: int, span_s: float) -> Timing:
    """The timing from the intervals (ns) directly."""
    if not len(d):
        return Timing(count, first, last, span_s, None, None, None, None, 0)
    # In the dtype given (float32 for a long log's intervals), a block at a time where it
    # can: a 10^7-step log needs a few copies of its intervals, not of float64 ones.
    if not np.issubdtype(d.dtype, np.floating):
        d = d.astype(np.float64)
    period = float(np.median(d))
    dropped = 0
    if period > 0:
        for i in range(0, len(d), 1 << 20):
            block = d[i : i + (1 << 20)].astype(np.float64)
            dropped += int(np.sum(np.maximum(np.rint(block / period) - 1, 0)))
    dev = np.abs(d - d.dtype.type(period))
    rate = len(d) / span_s if span_s > 0 else None
    return Timing(
        count, first, last, span_s, period / 1e9, rate,
        float(np.median(dev)) / 1e9, float(np.percentile(dev, 99)) / 1e9, dropped,
    )  # fmt: skip


def _ms(seconds: float) -> str:
    return f"{seconds * 1e3:.3g} ms"


def uneven_warnings(where: str, timing: Timing, what: str = "timestamps") -> list[str]:
    """Warnings for an uneven sequence: jitter over 10 % of the period, dropped ticks."""
    if timing.period_s is None or timing.jitter_p99_s is None or timing.period_s <= 0:
        return []
    jitter = timing.jitter_p99_s > JITTER_WARN * timing.period_s
    if not jitter and not timing.dropped:
        return []
    parts = [f"period {_ms(timing.period_s)}", f"jitter p99 {_ms(timing.jitter_p99_s)}"]
    if jitter:
        parts[-1] += f" (over {JITTER_WARN:.0%} of the period)".replace("%", " %")
    if timing.dropped:
        parts.append(f"{timing.dropped} dropped tick{'s' if timing.dropped != 1 else ''}")
    return [f"{where}: uneven {what}: {', '.join(parts)}"]

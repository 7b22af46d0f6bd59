"""What the aligner saw: per-column fill counts and the clock grid's jitter, in bounded memory."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

JITTER_RESOLUTION = 1 / 20000
"""Bin width of the clock-jitter histogram, as a share of the period."""
JITTER_BINS = 400_000


@dataclass
class ColumnStats:
    """How a column was filled."""

    column: str
    ticks: int = 0
    observed: int = 0
    stale: int = 0  # a sample existed in the episode, older than max_age
    never: int = 0  # no sample yet in the episode


@dataclass
class AlignStats:
    """What the grid looked like: the figures behind the warnings."""

    period_ns: float = 0.0
    max_age_ns: int = 0
    gap_ns: int = 0
    ticks: int = 0
    episodes: int = 0
    columns: dict[str, ColumnStats] = field(default_factory=dict)
    late: dict[str, int] = field(default_factory=dict)
    jitter_counts: np.ndarray | None = None  # histogram of |interval - period|
    dropped: int = 0

    def add_clock_intervals(self, d: np.ndarray) -> None:
        """Fold a clock grid's tick intervals (ns) in: constant memory, whatever the length."""
        if not len(d) or not self.period_ns:
            return
        if self.jitter_counts is None:
            self.jitter_counts = np.zeros(JITTER_BINS, np.int64)
        dev = np.abs(d.astype(np.float64) - self.period_ns)
        idx = np.minimum(dev / (self.period_ns * JITTER_RESOLUTION), JITTER_BINS - 1)
        self.jitter_counts += np.bincount(idx.astype(np.int64), minlength=JITTER_BINS)
        self.dropped += int(np.sum(np.maximum(np.rint(d / self.period_ns) - 1, 0)))

    def clock_jitter(self) -> tuple[float, float, int] | None:
        """(median, p99) of |interval - period| in ns and the dropped ticks, for a clock grid.

        From a histogram with bins of 1/20000 of the period (up to 20 periods).
        """
        counts = self.jitter_counts
        if counts is None or not counts.sum() or not self.period_ns:
            return None
        cum = np.cumsum(counts)
        width = self.period_ns * JITTER_RESOLUTION

        def quantile(q: float) -> float:
            k = int(np.searchsorted(cum, q * cum[-1], side="left"))
            return (k + 0.5) * width if k else 0.0

        return quantile(0.5), quantile(0.99), self.dropped

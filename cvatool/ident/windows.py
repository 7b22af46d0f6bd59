"""Window moments and the index layout of the stacked window (see :mod:`cvatool.ident.cva`)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]
Columns = Mapping[str, NDArray[Any]]
"""One chunk of rows: column name -> array (T,), every column of the same length."""

SPREAD_LIMIT = 1e140
"""Largest spread (max - min) of a channel, and the inverse of the smallest, that cvatool
computes with: the covariances hold squares of these spreads, and sums of them over the
windows, which must neither overflow nor underflow float64 (about 1e+-308)."""


@dataclass(frozen=True)
class WindowSet:
    """Moments of the stacked window ``z(t)`` over one set of windows.

    Attributes
    ----------
    label : str
        Which windows, e.g. ``"valid@l=3"``.
    count : int
        Number of windows ``N'``.
    mean : ndarray, shape (W*d,)
        Mean of ``z(t)`` (original units).
    cov : ndarray, shape (W*d, W*d)
        Mean-removed sample covariance of ``z(t)``, normalised by ``N'``.
    """

    label: str
    count: int
    mean: Array
    cov: Array


@dataclass
class WindowStats:
    """Per-class sums of the stacked window (see the module docstring).

    Attributes
    ----------
    l_max, k_max : int
        Largest past and future horizons ``L``, ``K``.
    m, q : int
        Input and output dimensions.
    shift : ndarray, shape (m+q,)
        Per-channel value subtracted before accumulating (limits cancellation).
    counts : ndarray of int64, shape (L+1, K+1)
        Windows per class ``(b, f)``.
    sums : ndarray, shape (L+1, K+1, W*d)
        Sum of the shifted ``z(t)`` per class.
    cross : ndarray, shape (L+1, K+1, W*d, W*d)
        Sum of ``z z^T`` (shifted) per class.
    episode_counts : ndarray of int64, shape (L+1, K+1)
        Windows per class when only episodes, not finiteness, are considered
        (to report windows skipped because of missing values).
    low, high : ndarray, shape (m+q,)
        Smallest and largest finite value of each channel over the rows given
        (``+inf``/``-inf`` for a channel never finite; NaN when the range
        was not recorded, as for statistics summed from per-episode arrays):
        the search checks that each channel's spread fits float64 moments
        (:data:`SPREAD_LIMIT`), where the range is known.
    """

    l_max: int
    k_max: int
    m: int
    q: int
    shift: Array
    counts: NDArray[np.int64]
    sums: Array
    cross: Array
    episode_counts: NDArray[np.int64]
    _cache: dict[tuple[int, int], WindowSet] = field(default_factory=dict, repr=False)
    low: Array = field(default_factory=lambda: np.zeros(0))
    high: Array = field(default_factory=lambda: np.zeros(0))

    def __post_init__(self) -> None:
        if self.low.shape != (self.d,):
            self.low, self.high = np.full(self.d, np.nan), np.full(self.d, np.nan)

    def see_range(self, low: Array, high: Array) -> None:
        """Widen the channels' value range by a block's (an unknown range becomes the block's)."""
        np.fmin(self.low, low, out=self.low)
        np.fmax(self.high, high, out=self.high)

    @property
    def d(self) -> int:
        """Channels per row, ``m + q``."""
        return self.m + self.q

    @classmethod
    def empty(cls, l_max: int, k_max: int, m: int, q: int, shift: ArrayLike) -> WindowStats:
        """Return statistics of no windows."""
        dim = (l_max + k_max) * (m + q)
        return cls(
            l_max,
            k_max,
            m,
            q,
            np.asarray(shift, dtype=np.float64).copy(),
            np.zeros((l_max + 1, k_max + 1), np.int64),
            np.zeros((l_max + 1, k_max + 1, dim)),
            np.zeros((l_max + 1, k_max + 1, dim, dim)),
            np.zeros((l_max + 1, k_max + 1), np.int64),
        )

    def reshifted(self, shift: ArrayLike) -> WindowStats:
        """Return the same statistics accumulated around another ``shift``.

        With ``z' = z + delta`` (``delta = old - new`` per channel, tiled over
        the W rows): ``sum z' = sum z + n delta`` and ``sum z' z'^T = sum z z^T
        + s delta^T + delta s^T + n delta delta^T``.
        """
        new = np.asarray(shift, dtype=np.float64)
        delta = np.tile(self.shift - new, self.l_max + self.k_max)
        n = self.counts[..., None].astype(np.float64)
        sums = self.sums + n * delta
        outer = self.sums[..., :, None] * delta[None, :]
        cross = (
            self.cross + outer + np.swapaxes(outer, -1, -2) + n[..., None] * np.outer(delta, delta)
        )
        return WindowStats(
            self.l_max,
            self.k_max,
            self.m,
            self.q,
            new.copy(),
            self.counts.copy(),
            sums,
            cross,
            self.episode_counts.copy(),
            low=self.low.copy(),
            high=self.high.copy(),
        )

    def merge(self, other: WindowStats) -> WindowStats:
        """Combine the statistics of two disjoint sets of windows (e.g. row ranges).

        Raises
        ------
        ValueError
            If the horizons or dimensions differ.
        """
        if (self.l_max, self.k_max, self.m, self.q) != (other.l_max, other.k_max, other.m, other.q):
            raise ValueError("cannot merge WindowStats with different l_max, k_max, m or q")
        if not np.array_equal(self.shift, other.shift):
            other = other.reshifted(self.shift)
        return WindowStats(
            self.l_max,
            self.k_max,
            self.m,
            self.q,
            self.shift.copy(),
            self.counts + other.counts,
            self.sums + other.sums,
            self.cross + other.cross,
            self.episode_counts + other.episode_counts,
            low=np.minimum(self.low, other.low),
            high=np.maximum(self.high, other.high),
        )

    def n_windows(self, l: int, k: int) -> int:
        """Number of windows valid for ``(l, k)``."""
        return int(self.counts[l:, k:].sum())

    def n_episode_windows(self, l: int, k: int) -> int:
        """Number of windows inside one episode for ``(l, k)``, finite or not."""
        return int(self.episode_counts[l:, k:].sum())

    def window_set(self, l: int, k: int) -> WindowSet:
        """Mean and covariance of ``z(t)`` over the windows valid for ``(l, k)``.

        Raises
        ------
        ValueError
            If no window is valid.
        """
        key = (l, k)
        if key not in self._cache:
            n = self.n_windows(l, k)
            if n == 0:
                raise ValueError(f"no window is valid for l={l}, k={k}")
            with np.errstate(over="ignore", invalid="ignore"):  # checked by the search
                s1 = self.sums[l:, k:].sum(axis=(0, 1))
                s2 = self.cross[l:, k:].sum(axis=(0, 1))
                mean_shifted = s1 / n
                cov = s2 / n - np.outer(mean_shifted, mean_shifted)
            cov = 0.5 * (cov + cov.T)
            mean = mean_shifted + np.tile(self.shift, self.l_max + self.k_max)
            self._cache[key] = WindowSet(f"valid@l={l}", n, mean, cov)
        return self._cache[key]


@dataclass(frozen=True)
class Layout:
    """Indices of the paper's vectors inside ``z(t)`` (see the module docstring)."""

    l_max: int
    m: int
    q: int

    def _u(self, lag: int) -> list[int]:
        base = (lag + self.l_max) * (self.m + self.q)
        return list(range(base, base + self.m))

    def _y(self, lag: int) -> list[int]:
        base = (lag + self.l_max) * (self.m + self.q) + self.m
        return list(range(base, base + self.q))

    def past(self, l: int, shift: int = 0) -> list[int]:
        """``p(t+shift) = [u(t+shift-1); ...; u(t+shift-l); y(t+shift-1); ...]`` (step 1)."""
        lags = range(shift - 1, shift - l - 1, -1)
        return [i for j in lags for i in self._u(j)] + [i for j in lags for i in self._y(j)]

    def future(self, k: int) -> list[int]:
        """``f(t) = [y(t); ...; y(t+k-1)]`` (step 1)."""
        return [i for j in range(k) for i in self._y(j)]

    def future_inputs(self, k: int) -> list[int]:
        """``[u(t); ...; u(t+k-1)]``, conditioned on in Larimore's CVA with inputs."""
        return [i for j in range(k) for i in self._u(j)]

    def u_now(self) -> list[int]:
        """``u(t)``."""
        return self._u(0)

    def y_now(self) -> list[int]:
        """``y(t)``."""
        return self._y(0)


@dataclass
class AgentStats:
    """Per-agent window statistics of one pass (or one row range) over a log.

    Attributes
    ----------
    inputs : list of str
        The input columns (shared by every agent).
    outputs : dict of str to list of str
        Each requested agent's output columns (empty: not in the log).
    stats : dict of str to WindowStats
        The accumulated statistics of each agent that has columns.
    """

    inputs: list[str] = field(default_factory=list)
    outputs: dict[str, list[str]] = field(default_factory=dict)
    stats: dict[str, WindowStats] = field(default_factory=dict)

    def merge(self, other: AgentStats) -> AgentStats:
        """Combine two row ranges' statistics (exact; see :meth:`WindowStats.merge`)."""
        merged = {a: st.merge(other.stats[a]) for a, st in self.stats.items()}
        return AgentStats(self.inputs, self.outputs, merged)

"""One agent's window sums per episode and chain level, and every agent's, with their totals.

The containers :func:`cvatool.ident.episodes.accumulate_episodes` fills:
:class:`EpisodeArrays` (one agent) and :class:`EpisodeStats` (a log), whose
integer-weighted totals are :class:`~cvatool.ident.windows.WindowStats` the
search takes as they are, and which merge by episode id.  The window sets
kept are :func:`window_chain`'s.  :mod:`cvatool.ident.episodes` re-exports
these names.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import OptionError
from .options import SearchOptions
from .windows import AgentStats, WindowStats

__all__ = ["EpisodeArrays", "EpisodeStats", "window_chain"]

Array = NDArray[np.float64]
Chain = tuple[tuple[int, int], ...]


def window_chain(options: SearchOptions) -> Chain:
    """The window sets ``(l, k)`` the search of ``options`` can ask for, ``l = 1 .. l_max``.

    Both coordinates never decrease along the chain (``k = l``, or a fixed k),
    so the sets nest.
    """
    big_l, _ = options.horizons()
    return tuple((lag, options.k_of(lag)) for lag in range(1, big_l + 1))


@dataclass
class EpisodeArrays:
    """One agent's window sums per episode and per chain level.

    Level ``j`` holds the windows valid for ``chain[j]`` but not for
    ``chain[j + 1]``; the windows valid for ``chain[j]`` are levels ``j``, ``j + 1``, ...

    Attributes
    ----------
    m, q, l_max, k_max : int
        Dimensions and horizons of the statistics.
    chain : tuple of (l, k)
        The window sets (:func:`window_chain`).
    shift : ndarray, shape (m+q,)
        The channel shift shared by every episode.
    counts, episode_counts : ndarray of int64, shape (E, J)
        Windows per episode and level (finite; within the episode only).
    sums : ndarray, shape (E, J, D)
    cross : ndarray, shape (E, J, D, D)
    """

    m: int
    q: int
    l_max: int
    k_max: int
    chain: Chain
    shift: Array
    counts: NDArray[np.int64]
    episode_counts: NDArray[np.int64]
    sums: Array
    cross: Array

    def resampled(self, weights: NDArray[np.int64]) -> EpisodeArrays:
        """The episodes drawn ``weights[e] > 0`` times, each one unit counted that often.

        What cross-validation inside a bootstrap replicate folds over: a drawn
        episode's copies stay together in one fold.
        """
        keep = np.flatnonzero(weights > 0)
        w = weights[keep]
        return EpisodeArrays(
            self.m,
            self.q,
            self.l_max,
            self.k_max,
            self.chain,
            self.shift,
            self.counts[keep] * w[:, None],
            self.episode_counts[keep] * w[:, None],
            self.sums[keep] * w[:, None, None],
            self.cross[keep] * w[:, None, None, None],
        )

    @property
    def n_episodes(self) -> int:
        """Number of episodes E."""
        return int(self.counts.shape[0])

    def total(self, weights: NDArray[np.int64] | None = None) -> WindowStats:
        """The statistics of the episodes taken ``weights[e]`` times each (None: once each)."""
        chain = self.chain
        if weights is None:
            weights = np.ones(self.n_episodes, dtype=np.int64)
        st = WindowStats.empty(self.l_max, self.k_max, self.m, self.q, self.shift)
        w = weights.astype(np.float64)
        counts = weights @ self.counts
        ep_counts = weights @ self.episode_counts
        sums = np.tensordot(w, self.sums, axes=1)
        cross = np.tensordot(w, self.cross, axes=1)
        for j, (lag, k) in enumerate(chain):
            st.counts[lag, k] = counts[j]
            st.episode_counts[lag, k] = ep_counts[j]
            st.sums[lag, k] = sums[j]
            st.cross[lag, k] = cross[j]
        return st


@dataclass
class EpisodeStats:
    """Every agent's window statistics, episode by episode, from one pass over a log.

    Attributes
    ----------
    inputs : list of str
        The input columns.
    outputs : dict of str to list of str
        Each requested agent's output columns (empty: not in the log).
    episodes : ndarray of int64, shape (E,)
        The episode ids, in order of first appearance.
    chain : tuple of (l, k)
        The window sets kept (:func:`window_chain`).
    agents : dict of str to EpisodeArrays
        The sums of each agent with columns.
    """

    inputs: list[str]
    outputs: dict[str, list[str]]
    episodes: NDArray[np.int64]
    chain: Chain
    agents: dict[str, EpisodeArrays] = field(default_factory=dict)

    @property
    def n_episodes(self) -> int:
        """Number of episodes E."""
        return int(self.episodes.shape[0])

    def weights_ok(self, weights: ArrayLike | None) -> NDArray[np.int64]:
        """``weights`` as E non-negative integers (all ones when None)."""
        if weights is None:
            return np.ones(self.n_episodes, dtype=np.int64)
        w = np.asarray(weights)
        if w.shape != (self.n_episodes,) or not np.issubdtype(w.dtype, np.integer) or (w < 0).any():
            raise OptionError(
                "weights",
                f"shape {w.shape}, dtype {w.dtype}",
                f"{self.n_episodes} non-negative integers (one per episode)",
            )
        return w.astype(np.int64)

    def total(self, weights: ArrayLike | None = None) -> AgentStats:
        """Every agent's statistics of the episodes taken ``weights[e]`` times each.

        ``None`` takes each episode once: the whole log's statistics (equal to
        one pass, :func:`cvatool.ident.agents.accumulate_agents`, to rounding).
        """
        w = self.weights_ok(weights)
        return AgentStats(
            list(self.inputs),
            dict(self.outputs),
            {a: arr.total(w) for a, arr in self.agents.items()},
        )

    def merge(self, other: EpisodeStats) -> EpisodeStats:
        """Both logs' (or row ranges') episodes; an episode id in both is summed.

        Raises
        ------
        ValueError
            If the columns, the chain or an agent's dimensions differ.
        """
        if (self.inputs, self.outputs, self.chain) != (other.inputs, other.outputs, other.chain):
            raise ValueError("cannot merge EpisodeStats of different columns or window sets")
        ids = list(dict.fromkeys([*self.episodes.tolist(), *other.episodes.tolist()]))
        pos = {e: i for i, e in enumerate(ids)}
        agents: dict[str, EpisodeArrays] = {}
        for a, x in self.agents.items():
            y = other.agents[a]
            if (x.m, x.q, x.l_max, x.k_max) != (y.m, y.q, y.l_max, y.k_max):
                raise ValueError(f"cannot merge EpisodeStats: agent {a}'s dimensions differ")
            parts = [x, y if np.array_equal(x.shift, y.shift) else _reshifted(y, x.shift)]
            agents[a] = _stack_into(parts, [self.episodes, other.episodes], pos, x.shift)
        return EpisodeStats(
            list(self.inputs), dict(self.outputs), np.array(ids, dtype=np.int64), self.chain, agents
        )


def _reshifted(x: EpisodeArrays, shift: Array) -> EpisodeArrays:
    """The same sums around another shift (:meth:`WindowStats.reshifted`, per episode)."""
    chain = x.chain
    out = [
        x.total(np.eye(x.n_episodes, dtype=np.int64)[e]).reshifted(shift)
        for e in range(x.n_episodes)
    ]
    sums = np.stack([np.stack([s.sums[lag, k] for lag, k in chain]) for s in out])
    cross = np.stack([np.stack([s.cross[lag, k] for lag, k in chain]) for s in out])
    return EpisodeArrays(
        x.m,
        x.q,
        x.l_max,
        x.k_max,
        chain,
        np.asarray(shift, dtype=np.float64).copy(),
        x.counts.copy(),
        x.episode_counts.copy(),
        sums,
        cross,
    )


def _stack_into(
    parts: Sequence[EpisodeArrays],
    ids: Sequence[NDArray[np.int64]],
    pos: dict[int, int],
    shift: Array,
) -> EpisodeArrays:
    x = parts[0]
    e, j = len(pos), x.counts.shape[1]
    d = x.sums.shape[2]
    out = EpisodeArrays(
        x.m,
        x.q,
        x.l_max,
        x.k_max,
        x.chain,
        shift.copy(),
        np.zeros((e, j), np.int64),
        np.zeros((e, j), np.int64),
        np.zeros((e, j, d)),
        np.zeros((e, j, d, d)),
    )
    for part, part_ids in zip(parts, ids, strict=True):
        for i, ep in enumerate(part_ids.tolist()):
            k = pos[ep]
            out.counts[k] += part.counts[i]
            out.episode_counts[k] += part.episode_counts[i]
            out.sums[k] += part.sums[i]
            out.cross[k] += part.cross[i]
    return out

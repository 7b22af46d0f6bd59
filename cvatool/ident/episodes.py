"""Window statistics per episode: the unit of resampling and of cross-validation.

A window never straddles two episodes, so a log's window statistics are the
exact sum of its episodes' (:meth:`cvatool.ident.windows.WindowStats.merge`).
:func:`accumulate_episodes` makes one streaming pass over a log and keeps, for
every agent and every episode, the sums of the few window sets the search
uses: the sets ``{b >= l, f >= k(l)}`` for ``l = 1 .. l_max``
(:func:`window_chain`), which nest, so each class of windows ``(b, f)`` of
:mod:`cvatool.ident.cva` is kept at the deepest set holding it.  Any
integer-weighted sum of episodes (:meth:`EpisodeStats.total`) is then a
:class:`~cvatool.ident.windows.WindowStats` the search takes as it is: a
bootstrap resample (weights = how often each episode is drawn), a
cross-validation fold's training part (weights 0/1), or the whole log
(weights 1, equal to one pass over the log up to rounding).

Memory: per agent and episode ``l_max`` sums of ``D x D`` matrices with
``D = (l_max + k_max)(m + q)``: 0.44 MB at ``l_max = k_max = 6``, ``m = 2``,
``q = 6``.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..contract import agent_columns, agent_names, input_columns
from ..errors import OptionError
from .accumulate import Accumulator, finite_means
from .options import SearchOptions
from .windows import AgentStats, Columns, WindowStats

__all__ = ["EpisodeArrays", "EpisodeStats", "accumulate_episodes", "window_chain"]

Array = NDArray[np.float64]
Chain = tuple[tuple[int, int], ...]


def window_chain(options: SearchOptions) -> Chain:
    """The window sets ``(l, k)`` the search of ``options`` can ask for, ``l = 1 .. l_max``.

    Both coordinates never decrease along the chain (``k = l``, or a fixed k),
    so the sets nest.
    """
    big_l, _ = options.horizons()
    return tuple((lag, options.k_of(lag)) for lag in range(1, big_l + 1))


def _levels(l_max: int, k_max: int, chain: Chain) -> NDArray[np.int64]:
    """For each class ``(b, f)``, the deepest chain set holding it (-1: none)."""
    out = np.full((l_max + 1, k_max + 1), -1, dtype=np.int64)
    for j, (lag, k) in enumerate(chain):
        out[lag:, k:] = j
    return out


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


def _matrix(chunk: Columns, columns: Sequence[str], rows: int) -> Array:
    out = np.empty((rows, len(columns)), dtype=np.float64)
    for j, c in enumerate(columns):
        out[:, j] = chunk[c]
    return out


class _Collector:
    """Per agent: one accumulator for the episode being read; finished episodes' level sums."""

    def __init__(self, m: int, q: int, l_max: int, k_max: int, shift: Array, chain: Chain) -> None:
        self.m, self.q, self.l_max, self.k_max, self.shift = m, q, l_max, k_max, shift
        self.chain = chain
        self.levels = _levels(l_max, k_max, chain)
        self.done: dict[int, tuple[NDArray[np.int64], NDArray[np.int64], Array, Array]] = {}
        self.acc: Accumulator | None = None

    def start(self) -> None:
        self.acc = Accumulator(self.l_max, self.k_max, self.m, self.q, shift=self.shift)

    def close(self, episode: int) -> None:
        assert self.acc is not None
        st = self.acc.finish()
        self.acc = None
        j = len(self.chain)
        counts, ep_counts = np.zeros(j, np.int64), np.zeros(j, np.int64)
        d = st.sums.shape[-1]
        sums, cross = np.zeros((j, d)), np.zeros((j, d, d))
        for b in range(self.l_max + 1):
            for f in range(self.k_max + 1):
                lev = self.levels[b, f]
                if lev < 0:
                    continue
                ep_counts[lev] += st.episode_counts[b, f]
                if st.counts[b, f]:
                    counts[lev] += st.counts[b, f]
                    sums[lev] += st.sums[b, f]
                    cross[lev] += st.cross[b, f]
        if episode in self.done:  # an episode id met again later: one resampling unit
            c0, e0, s0, x0 = self.done[episode]
            counts, ep_counts, sums, cross = c0 + counts, e0 + ep_counts, s0 + sums, x0 + cross
        self.done[episode] = (counts, ep_counts, sums, cross)

    def arrays(self, episodes: Sequence[int]) -> EpisodeArrays:
        parts = [self.done[e] for e in episodes]
        return EpisodeArrays(
            self.m,
            self.q,
            self.l_max,
            self.k_max,
            self.chain,
            self.shift,
            *(np.stack([p[i] for p in parts]) for i in range(4)),  # type: ignore[arg-type]
        )


def accumulate_episodes(
    chunks: Iterable[Columns],
    agents: Sequence[str] | None = None,
    inputs: Sequence[str] | None = None,
    options: SearchOptions | None = None,
) -> EpisodeStats:
    """One streaming pass over a log's chunks: every agent's statistics per episode.

    Parameters
    ----------
    chunks : iterable of mapping of str to ndarray
        Consecutive rows (as :func:`cvatool.ident.agents.identify_chunks`;
        ``episode`` absent = one episode 0).
    agents, inputs : sequence of str, optional
        The agents (default: every agent of the columns) and input columns
        (default: every ``u.*``).
    options : SearchOptions, optional
        The search the statistics are for (its horizons and window sets).

    Returns
    -------
    EpisodeStats
        With the episodes in order of first appearance.  Every agent's channels
        are shifted by the first chunk's finite means, as one pass does.
    """
    opts = options or SearchOptions()
    big_l, big_k = opts.horizons()
    chain = window_chain(opts)
    inp: list[str] = []
    outputs: dict[str, list[str]] = {}
    coll: dict[str, _Collector] = {}
    order: list[int] = []
    current: int | None = None
    started = False
    for chunk in chunks:
        rows = len(next(iter(chunk.values()))) if chunk else 0
        if not started:
            started = True
            cols = list(chunk)
            inp = list(inputs) if inputs is not None else input_columns(cols)
            for a in list(agents) if agents is not None else agent_names(cols):
                outputs[a] = agent_columns(cols, a)
        if rows == 0:
            continue
        if not coll:  # the first rows give the shifts, as in one pass
            for a, ycols in outputs.items():
                if ycols:
                    coll[a] = _Collector(
                        len(inp),
                        len(ycols),
                        big_l,
                        big_k,
                        finite_means(_matrix(chunk, inp + ycols, rows)),
                        chain,
                    )
        ep = (
            np.asarray(chunk["episode"], dtype=np.int64)
            if "episode" in chunk
            else np.zeros(rows, np.int64)
        )
        u = _matrix(chunk, inp, rows)
        ys = {a: _matrix(chunk, outputs[a], rows) for a in coll}
        cuts = [0, *(np.flatnonzero(ep[1:] != ep[:-1]) + 1).tolist(), rows]
        for lo, hi in zip(cuts[:-1], cuts[1:], strict=True):
            e = int(ep[lo])
            if e != current:
                if current is not None:
                    for c in coll.values():
                        c.close(current)
                if e not in order:
                    order.append(e)
                for c in coll.values():
                    c.start()
                current = e
            for a, c in coll.items():
                assert c.acc is not None
                c.acc.update(ep[lo:hi], u[lo:hi], ys[a][lo:hi])
    if current is not None:
        for c in coll.values():
            c.close(current)
    return EpisodeStats(
        inp,
        outputs,
        np.array(order, dtype=np.int64),
        chain,
        {a: c.arrays(order) for a, c in coll.items()},
    )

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

import numpy as np
from numpy.typing import NDArray

from ..contract import agent_columns, agent_names, input_columns
from .accumulate import Accumulator, finite_means
from .episode_stats import Array, Chain, window_chain
from .episode_stats import EpisodeArrays as EpisodeArrays
from .episode_stats import EpisodeStats as EpisodeStats
from .options import SearchOptions
from .windows import Columns

__all__ = ["EpisodeArrays", "EpisodeStats", "accumulate_episodes", "window_chain"]


def _levels(l_max: int, k_max: int, chain: Chain) -> NDArray[np.int64]:
    """For each class ``(b, f)``, the deepest chain set holding it (-1: none)."""
    out = np.full((l_max + 1, k_max + 1), -1, dtype=np.int64)
    for j, (lag, k) in enumerate(chain):
        out[lag:, k:] = j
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

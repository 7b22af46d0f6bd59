"""Streaming accumulation of :class:`WindowStats` (see :mod:`cvatool.ident.cva`)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import OptionError
from .linalg import single_blas_thread
from .toeplitz import window_gram
from .windows import WindowStats

Array = NDArray[np.float64]
PIECE_ROWS = 32768
"""Windows copied at a time for a per-class product (bounds that temporary to ~25 MB)."""


def _runs(
    clean: NDArray[np.bool_], episode: NDArray[np.int64]
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Clean rows before each row and clean rows from it on, in its clean run.

    A run is a maximal stretch of consecutive clean rows of one episode.
    Returns ``(before, remaining)``; meaningful for clean rows only.
    """
    r = clean.shape[0]
    idx = np.arange(r, dtype=np.int64)
    change = np.ones(r, dtype=bool)
    if r > 1:
        change[1:] = ~clean[:-1] | (episode[1:] != episode[:-1])
    start = np.maximum.accumulate(np.where(change, idx, 0))
    end_flag = np.ones(r, dtype=bool)
    if r > 1:
        end_flag[:-1] = ~clean[1:] | (episode[1:] != episode[:-1])
    end = np.minimum.accumulate(np.where(end_flag, idx, r)[::-1])[::-1]
    return idx - start, end - idx + 1


def finite_means(x: Array) -> Array:
    """Each column's mean over its finite values (0 for a column with none).

    The default shift of :class:`Accumulator`, taken on its first block of rows.
    """
    finite = np.isfinite(x)
    cnt = finite.sum(axis=0)
    tot = np.where(finite, x, 0.0).sum(axis=0)
    return np.where(cnt > 0, tot / np.maximum(cnt, 1), 0.0)


class Accumulator:
    """Streaming accumulation of :class:`WindowStats` (one pass, chunk by chunk).

    Rows arrive in time order via :meth:`update`; the last ``W - 1`` rows are
    carried to the next chunk so that windows straddling a chunk edge are
    counted once.  Only windows whose anchor row (global index, counting from
    ``row_offset`` for the first row given) lies in ``[anchor_start,
    anchor_stop)`` are counted, so that row ranges accumulated separately
    (each given the ``l_max`` rows before and ``k_max - 1`` rows after its
    anchors, see :func:`rows_needed`) merge exactly into one pass.

    Parameters
    ----------
    l_max, k_max : int
        Largest horizons ``L >= 1``, ``K >= 1``.
    m, q : int
        Input and output dimensions.
    shift : array_like, shape (m+q,), optional
        Value subtracted from each channel; by default the finite column means
        of the first chunk (keeps ``E[zz^T] - mean mean^T`` from losing digits).
    row_offset : int
        Global index of the first row given.
    anchor_start, anchor_stop : int, optional
        Global anchor range counted (default: all).
    block_rows : int
        Rows taken at a time: few, large BLAS calls (threads on a busy machine
        wait per call); per-class window copies are bounded by ``PIECE_ROWS``.
    """

    def __init__(
        self,
        l_max: int,
        k_max: int,
        m: int,
        q: int,
        *,
        shift: ArrayLike | None = None,
        row_offset: int = 0,
        anchor_start: int | None = None,
        anchor_stop: int | None = None,
        block_rows: int = 262144,
    ) -> None:
        if l_max < 1 or k_max < 1:
            raise OptionError("l_max", (l_max, k_max), "at least 1 (and k_max too)")
        self.l_max, self.k_max, self.m, self.q = l_max, k_max, m, q
        self.width = l_max + k_max
        self.anchor_start = -(2**62) if anchor_start is None else anchor_start
        self.anchor_stop = 2**62 if anchor_stop is None else anchor_stop
        self.block_rows = max(block_rows, self.width)
        self._stats: WindowStats | None = None
        self._shift = None if shift is None else np.asarray(shift, dtype=np.float64)
        d = m + q
        # Carry: l_max padding rows (not real, so never clean) before the first row.
        self._x = np.zeros((l_max, d))
        self._clean = np.zeros(l_max, dtype=bool)
        self._real = np.zeros(l_max, dtype=bool)
        self._ep = np.full(l_max, np.iinfo(np.int64).min, dtype=np.int64)
        self._start = row_offset - l_max  # global index of carry row 0
        self._pending: list[
            tuple[Array, NDArray[np.bool_], NDArray[np.bool_], NDArray[np.int64]]
        ] = []
        self._low, self._high = np.full(d, np.inf), np.full(d, -np.inf)
        self._n_pending = 0

    def update(self, episode: ArrayLike, u: ArrayLike, y: ArrayLike) -> None:
        """Add a chunk of consecutive rows (see :data:`Chunk`).

        Large chunks are taken in slices of ``block_rows`` rows, so the
        temporaries stay bounded whatever the chunk size.
        """
        ep = np.asarray(episode, dtype=np.int64).reshape(-1)
        uu = np.asarray(u, dtype=np.float64).reshape(ep.shape[0], self.m)
        yy = np.asarray(y, dtype=np.float64).reshape(ep.shape[0], self.q)
        step = self.block_rows
        for lo in range(0, ep.shape[0], step):
            self._update(ep[lo : lo + step], uu[lo : lo + step], yy[lo : lo + step])

    def _update(self, ep: NDArray[np.int64], uu: Array, yy: Array) -> None:
        x = np.concatenate([uu, yy], axis=1)
        finite = np.isfinite(x)
        if self._shift is None:
            self._shift = finite_means(x)
        if x.shape[0]:
            self._low = np.minimum(self._low, np.where(finite, x, np.inf).min(axis=0))
            self._high = np.maximum(self._high, np.where(finite, x, -np.inf).max(axis=0))
        xs = np.where(finite, x - self._shift, 0.0)
        self._push(xs, finite.all(axis=1), np.ones(ep.shape[0], bool), ep)

    def finish(self) -> WindowStats:
        """Flush the carried rows (``k_max - 1`` padding rows after the last); return the stats."""
        pad = self.k_max - 1
        if pad:
            self._push(
                np.zeros((pad, self.m + self.q)),
                np.zeros(pad, bool),
                np.zeros(pad, bool),
                np.full(pad, np.iinfo(np.int64).min, dtype=np.int64),
            )
        self._flush()
        if self._stats is None:
            self._stats = WindowStats.empty(
                self.l_max,
                self.k_max,
                self.m,
                self.q,
                np.zeros(self.m + self.q) if self._shift is None else self._shift,
            )
        self._stats.see_range(self._low, self._high)
        return self._stats

    def _push(
        self, xs: Array, clean: NDArray[np.bool_], real: NDArray[np.bool_], ep: NDArray[np.int64]
    ) -> None:
        # Small chunks wait until a block of ``block_rows`` rows is full.
        self._pending.append((xs, clean, real, ep))
        self._n_pending += xs.shape[0]
        if self._n_pending >= self.block_rows:
            self._flush()

    def _flush(self) -> None:
        if not self._pending:
            return
        if self._stats is None:
            shift = self._shift if self._shift is not None else np.zeros(self.m + self.q)
            self._stats = WindowStats.empty(self.l_max, self.k_max, self.m, self.q, shift)
        parts = self._pending
        self._pending, self._n_pending = [], 0
        xs, clean, real, ep = (np.concatenate([p[i] for p in parts]) for i in range(4))
        step = self.block_rows
        # One BLAS thread: the syrk calls here are a sixth of Z^T Z's flops, and
        # waking BLAS workers between calls stalled the pass 5x on a busy machine
        # (bench/bench_identify.py).  Scale out by row ranges instead (merge).
        # Values too large for float64 moments overflow here: the search reports
        # them (WindowStats.low/high), so numpy's warnings are not printed.
        with single_blas_thread(), np.errstate(over="ignore", invalid="ignore"):
            for lo in range(0, xs.shape[0], step):
                self._push_block(
                    xs[lo : lo + step],
                    clean[lo : lo + step],
                    real[lo : lo + step],
                    ep[lo : lo + step],
                )

    def _push_block(
        self, xs: Array, clean: NDArray[np.bool_], real: NDArray[np.bool_], ep: NDArray[np.int64]
    ) -> None:
        assert self._stats is not None
        L, K, W = self.l_max, self.k_max, self.width
        # Carry + block + W zero rows (padding for the lag sums, never a window's data).
        x = np.concatenate([self._x, xs, np.zeros((W, self.m + self.q))])
        cl = np.concatenate([self._clean, clean])
        rl = np.concatenate([self._real, real])
        e = np.concatenate([self._ep, ep])
        rows = cl.shape[0]
        n_win = rows - W + 1
        if n_win > 0:
            anchors = np.arange(L, L + n_win)
            glob = self._start + anchors
            inside = (glob >= self.anchor_start) & (glob < self.anchor_stop)
            before, remaining = _runs(cl, e)
            self._count_classes(
                rl, e, anchors, inside, (before, remaining) if np.array_equal(cl, rl) else None
            )
            b = np.minimum(before[anchors], L)
            f = np.minimum(remaining[anchors], K)
            ok = inside & cl[anchors] & (b >= 1)
            cls = np.where(ok, b * (K + 1) + f, -1)
            self._add_classes(x, cls, n_win)
        keep = min(W - 1, rows)
        self._start += rows - keep
        self._x, self._clean = x[rows - keep : rows].copy(), cl[rows - keep :].copy()
        self._real, self._ep = rl[rows - keep :].copy(), e[rows - keep :].copy()

    def _add_classes(self, x: Array, cls: NDArray[np.int64], n_win: int) -> None:
        """Add each class's count, sum and Gram matrix of the windows ``z``."""
        assert self._stats is not None
        st, K, W, d = self._stats, self.k_max, self.width, self.m + self.q
        # z(t) for the window starting at row s is x[s : s+W].ravel(): a strided view.
        z = np.lib.stride_tricks.as_strided(
            x, shape=(n_win, W * d), strides=(x.strides[0], x.strides[1]), writeable=False
        )
        dom = self.l_max * (K + 1) + K  # windows inside long clean runs
        n_dom = int(np.count_nonzero(cls == dom))
        toeplitz = n_win >= 2 * W and n_dom > n_win // 2
        if toeplitz:
            # Block-Toeplitz lag sums over all windows, minus those of the other classes.
            dom_sum, dom_gram = window_gram(x, n_win, W)
            st.counts[self.l_max, K] += n_dom
        present = np.flatnonzero(np.bincount(cls + 1)) - 1
        for c in present:
            if toeplitz and c == dom:
                continue
            if c < 0 and not toeplitz:
                continue
            rows = np.flatnonzero(cls == c)
            part_sum, part_gram = np.zeros(W * d), np.zeros((W * d, W * d))
            for lo in range(0, rows.shape[0], PIECE_ROWS):
                zc = z[rows[lo : lo + PIECE_ROWS]]  # copy of these windows (C order)
                part_sum += zc.sum(axis=0)
                part_gram += _gram(zc)
            if toeplitz:
                dom_sum -= part_sum
                dom_gram -= part_gram
            if c >= 0:
                bi, fi = divmod(int(c), K + 1)
                st.counts[bi, fi] += rows.shape[0]
                st.sums[bi, fi] += part_sum
                st.cross[bi, fi] += part_gram
        if toeplitz:
            st.sums[self.l_max, K] += dom_sum
            st.cross[self.l_max, K] += dom_gram

    def _count_classes(
        self,
        rl: NDArray[np.bool_],
        e: NDArray[np.int64],
        anchors: NDArray[np.int64],
        inside: NDArray[np.bool_],
        runs: tuple[NDArray[np.int64], NDArray[np.int64]] | None,
    ) -> None:
        """Count windows per class on episodes alone (``runs`` given when all rows are finite)."""
        assert self._stats is not None
        L, K = self.l_max, self.k_max
        before, remaining = runs if runs is not None else _runs(rl, e)
        b = np.minimum(before[anchors], L)
        f = np.minimum(remaining[anchors], K)
        ok = inside & rl[anchors]
        np.add.at(self._stats.episode_counts, (b[ok], f[ok]), 1)


def _gram(zc: Array) -> Array:
    """``zc^T zc`` for a C-ordered (rows, D) block.

    numpy computes ``a.T @ a`` by BLAS ``syrk`` (half the flops of a general
    product) and fills in the other triangle, so the result is exactly
    symmetric; no scipy import is needed.
    """
    out: Array = zc.T @ zc
    return out


def rows_needed(
    anchor_start: int, anchor_stop: int, l_max: int, k_max: int, n_rows: int
) -> tuple[int, int]:
    """Row range ``[lo, hi)`` an accumulation of anchors ``[anchor_start, anchor_stop)`` reads.

    Windows at ``t`` use rows ``t - l_max .. t + k_max - 1``.
    """
    return max(anchor_start - l_max, 0), min(anchor_stop + k_max - 1, n_rows)

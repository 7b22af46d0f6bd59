"""Gram matrix of consecutive stacked windows from lag sums (private; block-Toeplitz speed-up).

For rows ``x(0), x(1), ...`` (d channels) and windows ``z(s) = [x(s); ...;
x(s+W-1)]``, the Gram matrix of the windows ``s = 0 .. n-1`` is block-Toeplitz
up to edge terms:

    G[i, i+h] = sum_{s=i}^{n+i-1} x(s) x(s+h)^T = P_h(n0) - S_h(0, i) + S_h(n0, n+i)

with ``S_h(a, b) = sum_{s=a}^{b-1} x(s) x(s+h)^T`` and ``P_h(n0) = S_h(0, n0)``
for ``n0`` a multiple of 2W.  ``P_h(n0)`` for every lag comes from two BLAS
rank-k updates (``syrk``) of the rows reshaped into blocks of 2W rows, once
from row 0 and once from row W (views, no copies): a pair ``(s, s+h)`` lies
inside one block of one of the two alignments, and is taken from exactly one.
That is about 6 times fewer flops than ``Z^T Z`` (and no general ``gemm``,
whose threading behaved erratically on a busy machine).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def _lag_prefix(x: Array, start: int, count: int, width: int) -> Array:
    """``out[h, c] = S_h(start, start + c)`` for ``c = 0 .. count``, ``h < width``."""
    d = x.shape[1]
    out = np.zeros((width, count + 1, d, d))
    if count == 0:
        return out
    a = x[start : start + count]
    for h in range(width):
        prod = a[:, :, None] * x[start + h : start + h + count][:, None, :]
        np.cumsum(prod, axis=0, out=out[h, 1:])
    return out


def window_gram(x: Array, n: int, width: int) -> tuple[Array, Array]:
    """Sum and Gram matrix of the windows ``z(s) = x[s:s+width].ravel()``, ``s < n``.

    Parameters
    ----------
    x : ndarray, shape (R, d), C-ordered
        Rows; must have at least ``n + 2 * width - 1`` rows (pad with zeros:
        rows past ``n + width - 2`` only ever meet zero weights).
    n : int
        Number of windows (``n >= 2 * width``).
    width : int
        Rows per window ``W``.

    Returns
    -------
    sums : ndarray, shape (W d,)
    gram : ndarray, shape (W d, W d)
    """
    d = x.shape[1]
    w = width
    span = 2 * w
    blocks = (n - 1) // span
    n0 = blocks * span
    lag = np.zeros((w, d, d))
    if blocks:
        # Two alignments of blocks of 2W rows (views, no copies), each a rank-k update.
        ga = _sym_blocks(x[:n0].reshape(blocks, span * d), span, d)
        gb = _sym_blocks(x[w : n0 + w].reshape(blocks, span * d), span, d)
        for h in range(w):
            # A pair (s, s+h) with s mod 2W = rho lies in one A block if rho + h < 2W,
            # otherwise in one B block (at position rho - W): each pair counted once.
            ra = np.arange(span - h)
            rb = np.arange(span - h, span) - w
            lag[h] = ga[ra, :, ra + h, :].sum(axis=0) + gb[rb, :, rb + h, :].sum(axis=0)
    head = _lag_prefix(x, 0, w - 1, w)  # S_h(0, i), i < W
    tail = _lag_prefix(x, n0, n - n0 + w - 1, w)  # S_h(n0, n0 + c)
    gram = np.empty((w * d, w * d))
    for i in range(w):
        for h in range(w - i):
            blk = lag[h] - head[h, i] + tail[h, n - n0 + i]
            j = i + h
            gram[i * d : (i + 1) * d, j * d : (j + 1) * d] = blk
            gram[j * d : (j + 1) * d, i * d : (i + 1) * d] = blk.T
    # Block i of the sum is x(i) + ... + x(n+i-1): rows w-1 .. n-1 are common to all i.
    common = x[w - 1 : n].sum(axis=0)
    sums = np.concatenate(
        [common + x[i : w - 1].sum(axis=0) + x[n : n + i].sum(axis=0) for i in range(w)]
    )
    return sums, gram


def _sym_blocks(y: Array, blocks: int, d: int) -> Array:
    """``y^T y`` (numpy uses ``syrk`` for ``a.T @ a``, exactly symmetric), as 4 block axes."""
    out: Array = (y.T @ y).reshape(blocks, d, blocks, d)
    return out

"""Gram matrix of consecutive stacked windows from lag sums (private; block-Toeplitz speed-up).

For rows ``x(0), x(1), ...`` (d channels) and windows ``z(s) = [x(s); ...;
x(s+W-1)]``, the Gram matrix of the windows ``s = 0 .. n-1`` is block-Toeplitz
up to edge terms:

    G[i, i+h] = sum_{s=i}^{n+i-1} x(s) x(s+h)^T = P_h(n0) - S_h(0, i) + S_h(n0, n+i)

with ``S_h(a, b) = sum_{s=a}^{b-1} x(s) x(s+h)^T`` and ``P_h(n0) = S_h(0, n0)``
for ``n0 = W * floor(n / W)``.  ``P_h(n0)`` for every lag comes from two BLAS
products of the rows reshaped into blocks of W (``Y = x[:n0]`` as (n0/W, W d)
and ``Y2`` the next blocks): pairs inside one block are blocks of ``Y^T Y``,
pairs across two blocks blocks of ``Y^T Y2``.  That is about 4 times fewer
flops than ``Z^T Z`` and needs no copy of the window matrix.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.linalg.blas import dgemm, dsyrk

Array = NDArray[np.float64]


def _lag_prefix(x: Array, start: int, count: int, width: int) -> Array:
    """``out[h, c] = S_h(start, start + c)`` for ``c = 0 .. count``, ``h < width``."""
    d = x.shape[1]
    out = np.zeros((width, count + 1, d, d))
    if count == 0:
        return out
    a = x[start:start + count]
    for h in range(width):
        prod = a[:, :, None] * x[start + h:start + h + count][:, None, :]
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
    blocks = n // w
    n0 = blocks * w
    y1 = x[:n0].reshape(blocks, w * d)
    y2 = x[w:n0 + w].reshape(blocks, w * d)
    g0 = dsyrk(1.0, y1.T, lower=0)  # Fortran view of y1: no copy
    g0 = (np.triu(g0) + np.triu(g0, 1).T).reshape(w, d, w, d)
    g1 = np.asarray(dgemm(1.0, y1.T, y2.T, trans_b=1)).reshape(w, d, w, d)  # Y1^T Y2
    lag = np.empty((w, d, d))
    for h in range(w):
        a_in = np.arange(w - h)
        a_out = np.arange(w - h, w)
        lag[h] = g0[a_in, :, a_in + h, :].sum(axis=0) + g1[a_out, :, a_out + h - w, :].sum(axis=0)
    head = _lag_prefix(x, 0, w - 1, w)  # S_h(0, i), i < W
    tail = _lag_prefix(x, n0, n - n0 + w - 1, w)  # S_h(n0, n0 + c)
    gram = np.empty((w * d, w * d))
    for i in range(w):
        for h in range(w - i):
            blk = lag[h] - head[h, i] + tail[h, n - n0 + i]
            j = i + h
            gram[i * d:(i + 1) * d, j * d:(j + 1) * d] = blk
            gram[j * d:(j + 1) * d, i * d:(i + 1) * d] = blk.T
    # Block i of the sum is x(i) + ... + x(n+i-1): rows w-1 .. n-1 are common to all i.
    common = x[w - 1:n].sum(axis=0)
    sums = np.concatenate([common + x[i:w - 1].sum(axis=0) + x[n:n + i].sum(axis=0)
                           for i in range(w)])
    return sums, gram

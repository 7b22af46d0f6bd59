"""One-pass accumulation of the stacked window covariance for CVA (paper Eqs. 1-5).

Arrays are ``(n_samples, n_channels)``: time on axis 0.  Each row ``x(t) =
[u(t); y(t)]`` has ``d = m + q`` channels.  For the largest lags ``L = l_max``
and ``K = k_max`` the stacked window anchored at ``t`` is

    z(t) = [x(t-L); x(t-L+1); ...; x(t+K-1)]        (W = L + K rows, W*d values)

Every vector of the search is a sub-vector of ``z(t)``: the past ``p(t)``
(paper step 1), the future ``f(t)``, the future inputs ``[u(t)..u(t+k-1)]``
and the least-squares terms ``p(t+1), y(t), u(t)`` of Eq. 2.  So every
covariance is a sub-block of the covariance of ``z(t)`` over a window set.

A window at ``t`` is valid for ``(l, k)`` when rows ``t-l .. t+k-1`` lie in one
episode and are finite.  With ``b(t)`` the clean rows before ``t`` and ``f(t)``
the clean rows from ``t`` on (same episode, capped at ``L`` and ``K``), it is
valid iff ``b >= l`` and ``f >= k``.  :func:`accumulate` keeps the count, sum
and cross-product matrix of ``z`` for each class ``(b, f)``; the statistics of
any window set ``{b >= l, f >= k}`` are exact suffix sums over classes.

Sums are taken around a per-channel ``shift`` (the first chunk's means) so
that ``E[zz^T] - mean mean^T`` keeps its digits on data with large means.
Windows inside long clean runs (class ``(L, K)``) are summed from block-Toeplitz
lag sums (:mod:`cvatool.ident.toeplitz`); the other classes by BLAS ``syrk`` on
their copied windows.  The whole log's window (Hankel) matrix is never built.

Example
-------
>>> import numpy as np
>>> from cvatool import ident
>>> from cvatool.ident import cva
>>> rng = np.random.default_rng(0)
>>> u = rng.normal(size=(500, 1)); y = np.convolve(u[:, 0], [0, 1, .5])[:500, None]
>>> stats = cva.accumulate([(np.zeros(500, int), u, y + 0.1 * rng.normal(size=(500, 1)))], 2, 2)
>>> ident.search(stats, ident.SearchOptions(procedure="aic", l_max=2)).n
2
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import OptionError
from .accumulate import Accumulator, rows_needed
from .linalg import condition, inv_sqrt_sym
from .windows import Layout, WindowSet, WindowStats

__all__ = [
    "Accumulator",
    "CanonicalFit",
    "Chunk",
    "Layout",
    "WindowSet",
    "WindowStats",
    "accumulate",
    "canonical_fit",
    "rows_needed",
]

Array = NDArray[np.float64]
Chunk = tuple[ArrayLike, ArrayLike, ArrayLike]
"""One chunk of rows: ``(episode (T,), u (T, m), y (T, q))``."""


def accumulate(
    chunks: Iterable[Chunk],
    l_max: int,
    k_max: int,
    *,
    shift: ArrayLike | None = None,
    row_offset: int = 0,
    anchor_start: int | None = None,
    anchor_stop: int | None = None,
    block_rows: int = 262144,
) -> WindowStats:
    """Accumulate :class:`WindowStats` in one streaming pass over chunks of rows.

    Parameters
    ----------
    chunks : iterable of (episode (T,), u (T, m), y (T, q))
        Consecutive rows in time order; NaN marks a missing value.
    l_max, k_max : int
        Largest past horizon ``l`` and future horizon ``k`` the search will use.
    shift, row_offset, anchor_start, anchor_stop, block_rows
        See :class:`Accumulator`.  To split a log of ``N`` rows by anchor
        ranges, give each part the rows :func:`rows_needed` returns, with
        ``row_offset`` its first row; the parts' stats merge exactly.

    Returns
    -------
    WindowStats

    Raises
    ------
    OptionError
        If no chunk is given.
    """
    it: Iterator[Chunk] = iter(chunks)
    acc: Accumulator | None = None
    for ep, u, y in it:
        ua, ya = np.asarray(u, dtype=np.float64), np.asarray(y, dtype=np.float64)
        if acc is None:
            m = ua.shape[1] if ua.ndim == 2 else 1
            q = ya.shape[1] if ya.ndim == 2 else 1
            acc = Accumulator(
                l_max,
                k_max,
                m,
                q,
                shift=shift,
                row_offset=row_offset,
                anchor_start=anchor_start,
                anchor_stop=anchor_stop,
                block_rows=block_rows,
            )
        acc.update(ep, ua, ya)
    if acc is None:
        raise OptionError("chunks", "none", "at least one chunk of rows")
    return acc.finish()


@dataclass(frozen=True)
class CanonicalFit:
    """CVA of one ``(l, k)`` on one window set (paper steps 1-4, Eqs. 4-5).

    Attributes
    ----------
    l, k : int
        Horizons.
    windows : WindowSet
        The windows used (label, count, moments).
    correlations : ndarray, shape (min(l(m+q), kq),)
        Canonical correlations, the singular values ``S_aux`` of Eq. 4.
    state_matrix : ndarray, shape (min(l(m+q), kq), l(m+q))
        ``U = U_aux^T Spp^{-1/2}`` (rows in order of decreasing correlation);
        ``mu(t) = [I_n 0] U (p(t) - past_mean)`` (Eq. 5).
    past_mean : ndarray, shape (l(m+q),)
        Mean of ``p(t)`` over the windows.
    state_moments : ndarray, shape (2r+q+m, 2r+q+m)
        Covariance of ``[mu_r(t+1); y(t); mu_r(t); u(t)]``, the terms of Eq. 2
        for all ``r`` canonical states (order n uses the first n of each mu).
    """

    l: int
    k: int
    windows: WindowSet
    correlations: Array
    state_matrix: Array
    past_mean: Array
    state_moments: Array


def canonical_fit(
    ws: WindowSet, layout: Layout, l: int, k: int, *, project: bool = True
) -> CanonicalFit:
    """Canonical variate analysis of ``p(t)`` and ``f(t)`` over one window set.

    Eq. 4: SVD of ``Spp^{-1/2} Spf Sff^{-1/2}`` with symmetric inverse square
    roots, computed on the standardised channels (each divided by its standard
    deviation over the windows; canonical correlations and variates do not
    change, the accuracy does).  With ``project`` the three covariances are
    first conditioned on the future inputs ``[u(t)..u(t+k-1)]`` (their
    least-squares effect removed: Larimore 1990; Katayama 2005, Sec. 10.6;
    docs/notes.md, note 9).  The state is still
    computed from the raw mean-removed past: ``mu(t) = [I_n 0] U (p(t) - pbar)``.

    Raises
    ------
    cvatool.errors.SingularCovarianceError
        If a covariance that must be regular is singular.
    """
    ip, jf, ju = layout.past(l), layout.future(k), layout.future_inputs(k)
    s = ws.cov
    npast, nfut = len(ip), len(jf)
    # Standardise every channel first (diagonal scaling): the canonical variates
    # are invariant to it, and it keeps channels of very different scales from
    # costing digits or looking singular.  U is mapped back to the raw p below.
    sel = ip + jf + (ju if project else [])
    sd = np.sqrt(np.diag(s)[sel])
    sd = np.where(sd > 0.0, sd, 1.0)
    z = s[np.ix_(sel, sel)] / np.outer(sd, sd)
    npf = npast + nfut
    if project:
        # S_ab|u = S_ab - S_au S_uu^{-1} S_ub for a, b in {p, f}: one solve for both.
        zpf = condition(
            z[:npf, :npf],
            z[:npf, npf:],
            z[npf:, npf:],
            z[npf:, :npf],
            "the covariance of the future inputs",
        )
    else:
        zpf = z[:npf, :npf]
    spp, sff, spf = zpf[:npast, :npast], zpf[npast:, npast:], zpf[:npast, npast:]
    wp = inv_sqrt_sym(spp, f"the past covariance at l={l}")
    wf = inv_sqrt_sym(sff, f"the future covariance at k={k}")
    u_aux, s_aux, _ = np.linalg.svd(wp @ spf @ wf)  # Eq. 4
    r = min(npast, nfut)
    state = (u_aux[:, :r].T @ wp) / sd[:npast]  # U = U_aux^T Spp^{-1/2}, on the raw p(t)
    it = layout.past(l, shift=1) + layout.y_now() + ip + layout.u_now()
    q, m, npast = len(layout.y_now()), len(layout.u_now()), len(ip)
    # mu(t+1) = U p(t+1) and mu(t) = U p(t), both around the mean of p(t) (Eq. 5).
    t = np.zeros((2 * r + q + m, 2 * npast + q + m))
    t[:r, :npast] = state
    t[r : r + q, npast : npast + q] = np.eye(q)
    t[r + q : 2 * r + q, npast + q : 2 * npast + q] = state
    t[2 * r + q :, 2 * npast + q :] = np.eye(m)
    moments = t @ s[np.ix_(it, it)] @ t.T
    return CanonicalFit(
        l, k, ws, np.clip(s_aux[:r], 0.0, 1.0), state, ws.mean[ip], 0.5 * (moments + moments.T)
    )

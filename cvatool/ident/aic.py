"""Theta by least squares (Eq. 2) and AIC (Eqs. 6-7) of one canonical fit.

Every number here comes from the small moment matrices of
:class:`cvatool.ident.windows.WindowStats`; no data-sized array is touched.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..errors import SingularCovarianceError
from . import cva
from .linalg import nested_residuals

Array = NDArray[np.float64]


@dataclass(frozen=True)
class OrderFit:
    """Theta (Eq. 3), R and AIC (Eq. 6) of order n on one canonical fit."""

    n: int
    A: Array
    B: Array
    C: Array
    D: Array
    R: Array
    log_det_R: float
    aic: float


def n_params(n: int, q: int, m: int) -> int:
    """lambda(n) = n(2q + m) + qm + q(q+1)/2 (Eq. 7 with p = q, docs/notes.md, note 1)."""
    return n * (2 * q + m) + q * m + q * (q + 1) // 2


def n_range(l: int, k: int, m: int, q: int) -> int:
    """Largest order, min(l(m+q), kq) (text after Eq. 7)."""
    return min(l * (m + q), k * q)


def order_fit(cf: cva.CanonicalFit, n: int, m: int, q: int) -> OrderFit:
    """Least squares for Theta on Eq. 2 and the AIC of Eq. 6 for order ``n``.

    ``[mu(t+1); y(t)] = Theta [mu(t); u(t)] + e`` with intercept (means removed);
    ``R = sum eps eps^T / N'`` over the y-part residuals ``eps`` is the residual
    covariance ``Syy - Syr Srr^{-1} Sry``, computed by Cholesky elimination.

    Raises
    ------
    cvatool.errors.SingularCovarianceError
        If the regressors or R are singular.
    """
    r = cf.state_matrix.shape[0]
    # [mu_n(t+1); y(t); mu_n(t); u(t)] inside [mu_r(t+1); y(t); mu_r(t); u(t)].
    idx = np.r_[0:n, r : r + q, r + q : r + q + n, 2 * r + q : 2 * r + q + m]
    h = cf.state_moments[np.ix_(idx, idx)]
    tgt, reg = slice(0, n + q), slice(n + q, 2 * n + q + m)
    try:
        theta = np.linalg.solve(h[reg, reg], h[reg, tgt]).T
    except np.linalg.LinAlgError as err:
        raise SingularCovarianceError(f"the regressors [mu(t); u(t)] at n={n}", 0, n + m) from err
    # R = Cov(y | mu_n, u) by elimination (no cancellation at high SNR).
    joint = h[
        np.ix_(np.r_[n + q : 2 * n + q + m, n : n + q], np.r_[n + q : 2 * n + q + m, n : n + q])
    ]
    resid = nested_residuals(joint, n + m, rtol=0.0)
    if len(resid) <= n + m:
        raise SingularCovarianceError(
            f"the regressors [mu(t); u(t)] at n={n}", len(resid) - 1, n + m
        )
    r = resid[-1]
    sign, logdet = np.linalg.slogdet(r)
    if sign <= 0:
        raise SingularCovarianceError(f"the residual covariance R at n={n}", 0, q)
    count = cf.windows.count
    aic = count * logdet + 2 * n_params(n, q, m)  # Eq. 6
    return OrderFit(
        n, theta[:n, :n], theta[:n, n:], theta[n:, :n], theta[n:, n:], r, float(logdet), float(aic)
    )


def log_det_table(
    cf: cva.CanonicalFit, ns: Sequence[int], m: int, q: int
) -> tuple[list[tuple[int, float, float]], int | None]:
    """``(n, log|R|, AIC)`` for the orders in ``ns``, from one elimination.

    The y-rows of Eq. 2 regress ``y(t)`` on ``[u(t); mu_1(t); ...; mu_n(t)]``:
    order n's regressors are the first ``m + n`` of the largest order's, so
    every R comes from one Cholesky elimination of the covariance of ``[u(t);
    mu_r(t); y(t)]`` (:func:`cvatool.ident.linalg.nested_residuals`).  R is the same
    as :func:`order_fit`'s; AIC is Eq. 6 with lambda of Eq. 7.

    Returns
    -------
    rows : list of (n, log_det_R, aic)
    first_collinear : int or None
        The smallest order whose regressors are collinear (``mu_n(t)`` is a
        combination of ``u(t)`` and the previous states); it and every larger
        order are left out.

    Raises
    ------
    cvatool.errors.SingularCovarianceError
        If ``u(t)`` itself is collinear, or an R is singular.
    """
    r = cf.state_matrix.shape[0]
    idx = np.r_[2 * r + q : 2 * r + q + m, r + q : 2 * r + q, r : r + q]  # u(t), mu_r(t), y(t)
    resid = nested_residuals(cf.state_moments[np.ix_(idx, idx)], m + r)
    if len(resid) <= m:
        raise SingularCovarianceError("the covariance of the inputs u(t)", len(resid) - 1, m)
    out = []
    first_bad = None
    for n in ns:
        if m + n >= len(resid):
            first_bad = n if first_bad is None else min(first_bad, n)
            continue
        sign, logdet = np.linalg.slogdet(resid[m + n])
        if sign <= 0:
            raise SingularCovarianceError(f"the residual covariance R at n={n}", 0, q)
        out.append((n, float(logdet), float(cf.windows.count * logdet + 2 * n_params(n, q, m))))
    return out, first_bad

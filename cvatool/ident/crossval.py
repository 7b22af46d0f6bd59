"""Held-out one-step prediction error by episodes, and a search rule on it (``l_rule="cv-1se"``).

Cross-validation by episodes (Stone 1974; the folds are whole episodes, so
that no held-out window shares rows with a training window): for fold ``f``
the model ``(l, n)`` is fitted on the other episodes' windows
(:meth:`cvatool.ident.episodes.EpisodeStats.total` with weights 0/1) and its
one-step predictor ``y_hat(t) = ybar + C mu(t) + D (u(t) - ubar)``, ``mu(t) =
[I_n 0] U (p(t) - pbar)`` (Eq. 5), is applied to fold ``f``'s windows.  The
error ``e(t) = y(t) - y_hat(t)`` is affine in the stacked window ``z(t)``,
``e = G z + g``, so its second moment over the fold follows exactly from the
fold's window moments: ``E[e e^T] = G S G^T + (G m + g)(G m + g)^T`` with
``m``, ``S`` the fold's mean and covariance of ``z``.  The score of ``(l, n)``
is ``log det`` of the pooled held-out error moment (the held-out counterpart
of log|R|, in the same units).

The rule ``cv-1se`` replaces step 2 of the paper's procedure (no threshold):
at each l the order is the n of least held-out score; l goes on to ``l + 1``
while ``l + 1`` (at its best n) beats ``l`` (at its best n), compared on the
windows valid at ``l + 1`` (docs/notes.md, note 11), by more than one standard
error of the fold-wise differences: the one-standard-error rule (Breiman,
Friedman, Olshen & Stone 1984, Sec. 3.4.3; Hastie, Tibshirani & Friedman 2009,
Sec. 7.10), the simplest model whose error is not clearly worse.  A
comparison needs :data:`MIN_COMPARE` episodes holding windows (fewer give no
standard error worth the name): without it, l stays.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ..errors import IdentificationError, SingularCovarianceError
from . import cva
from .aic import n_range, order_fit
from .options import SearchOptions

if TYPE_CHECKING:
    from .episodes import EpisodeArrays

__all__ = ["MIN_COMPARE", "MIN_FOLDS", "FoldScores", "cv_select", "heldout_scores"]

Array = NDArray[np.float64]
MIN_FOLDS = 2
"""Folds (episodes with windows) a held-out score needs."""
MIN_COMPARE = 3
"""Folds a comparison of two horizons needs: the standard error of fewer is not an estimate."""


@dataclass(frozen=True)
class FoldScores:
    """Held-out scores of the orders of one l on one window set.

    Attributes
    ----------
    l, lw : int
        The model's past horizon and the window set (windows valid at ``lw``).
    ns : tuple of int
        The orders scored.
    pooled : ndarray, shape (len(ns),)
        ``log det`` of the pooled held-out error moment, per order.
    per_fold : ndarray, shape (F, len(ns))
        The same per fold (NaN where a fold has too few windows).
    weights : ndarray, shape (F,)
        Held-out windows of each fold.
    """

    l: int
    lw: int
    ns: tuple[int, ...]
    pooled: Array
    per_fold: Array
    weights: Array

    def best(self) -> int:
        """Index of the order with the least pooled score (the smallest n on ties)."""
        return int(np.argmin(self.pooled))


def _logdet(m: Array) -> float:
    sign, val = np.linalg.slogdet(m)
    return float(val) if sign > 0 else math.nan


def heldout_scores(
    arr: EpisodeArrays, opts: SearchOptions, l: int, lw: int, ns: Sequence[int] | None = None
) -> FoldScores:
    """Leave-one-episode-out scores of model ``l`` (orders ``ns``) on the windows valid at ``lw``.

    Raises
    ------
    IdentificationError
        Fewer than :data:`MIN_FOLDS` episodes hold windows valid at ``lw``, or
        a training part's covariance is singular.
    """
    k, kw = opts.k_of(l), opts.k_of(lw)
    lev = next(j for j, c in enumerate(arr.chain) if c == (lw, kw))
    held = arr.counts[:, lev:].sum(axis=1)
    folds = np.flatnonzero(held > 0)
    if folds.shape[0] < MIN_FOLDS:
        raise IdentificationError(
            "",
            f"cross-validation needs windows valid at l={lw} in at "
            f"least {MIN_FOLDS} episodes, found {folds.shape[0]}",
        )
    top = n_range(l, k, arr.m, arr.q)
    orders = tuple(n for n in (ns if ns is not None else range(1, top + 1)) if n <= top)
    layout = cva.Layout(arr.l_max, arr.m, arr.q)
    yi, ui, ip = layout.y_now(), layout.u_now(), layout.past(l)
    n_ep = arr.counts.shape[0]
    total = np.zeros((len(orders), arr.q, arr.q))
    per_fold = np.full((folds.shape[0], len(orders)), math.nan)
    for fi, f in enumerate(folds):
        w = np.ones(n_ep, dtype=np.int64)
        w[f] = 0
        train = arr.total(w).window_set(lw, kw)
        test = arr.total(np.eye(n_ep, dtype=np.int64)[f]).window_set(lw, kw)
        try:
            cf = cva.canonical_fit(
                train, layout, l, k, project=opts.future_inputs == "project" and arr.m > 0
            )
        except SingularCovarianceError as err:
            raise IdentificationError("", f"{err} without episode {f}") from err
        ybar, ubar = train.mean[yi], train.mean[ui]
        for j, n in enumerate(orders):
            try:
                fit = order_fit(cf, n, arr.m, arr.q)
            except SingularCovarianceError as err:
                raise IdentificationError("", f"{err} without episode {f}") from err
            g_mat = np.zeros((arr.q, test.mean.shape[0]))
            g_mat[:, yi] = np.eye(arr.q)
            cu = fit.C @ cf.state_matrix[:n]
            g_mat[:, ip] -= cu
            g_mat[:, ui] -= fit.D
            g0 = -ybar + cu @ cf.past_mean + fit.D @ ubar
            bias = g_mat @ test.mean + g0
            mom = g_mat @ test.cov @ g_mat.T + np.outer(bias, bias)
            total[j] += test.count * mom
            if test.count > 2 * arr.q:
                per_fold[fi, j] = _logdet(mom)
    weights = held[folds].astype(np.float64)
    pooled = np.array([_logdet(t / weights.sum()) for t in total])
    return FoldScores(l, lw, orders, pooled, per_fold, weights)


def _difference(a: FoldScores, b: FoldScores) -> tuple[float, float]:
    """Pooled gain of ``b`` over ``a`` (each at its best order) and its standard error.

    The standard error is that of the window-weighted mean of the fold-wise
    differences; with fewer than :data:`MIN_COMPARE` folds it is infinite (no
    longer past is shown to be better).
    """
    gain = float(a.pooled[a.best()] - b.pooled[b.best()])
    d = a.per_fold[:, a.best()] - b.per_fold[:, b.best()]
    ok = np.isfinite(d)
    k = int(ok.sum())
    if k < MIN_COMPARE:
        return gain, math.inf
    w = a.weights[ok] / a.weights[ok].sum()
    mean = float(w @ d[ok])
    var = float(w @ (d[ok] - mean) ** 2) * k / (k - 1)
    return gain, math.sqrt(var / k)


def cv_select(
    arr: EpisodeArrays,
    agent: str,
    opts: SearchOptions,
    lags: Sequence[int],
    aic_order: Callable[[int], int],
) -> tuple[int, int, list[str]]:
    """The ``cv-1se`` rule on one agent's per-episode statistics: ``(l, n, notes)``.

    l goes on to the next lag only while the held-out comparison shows it
    better by more than one standard error; where it cannot be made (fewer
    than :data:`MIN_COMPARE` episodes with windows, or a singular training
    part) l stays.  The order is the held-out best at the chosen l, or
    ``aic_order(l)`` (the AIC-best n) where fewer than :data:`MIN_FOLDS`
    episodes hold its windows.
    """
    last = lags[-1]
    why = f"cv-1se: reached l_max={last}"
    chosen = last
    for pos, lag in enumerate(lags[:-1]):
        nxt = lags[pos + 1]
        try:
            here = heldout_scores(arr, opts, lag, nxt)
            there = heldout_scores(arr, opts, nxt, nxt)
        except IdentificationError as err:
            chosen, why = lag, f"cv-1se: l={nxt} not compared ({err.problem})"
            break
        gain, se = _difference(here, there)
        if gain <= se:
            folds = int(np.isfinite(here.per_fold[:, here.best()]).sum())
            chosen = lag
            why = f"cv-1se: held-out log det fell by {gain:.3f} from l={lag} to l={nxt}, " + (
                f"not more than its standard error {se:.3f} ({folds} episodes)"
                if math.isfinite(se)
                else f"too few episodes to compare ({folds} < {MIN_COMPARE})"
            )
            break
    try:
        own = heldout_scores(arr, opts, chosen, chosen)
        n = own.ns[own.best()]
    except IdentificationError as err:
        n = aic_order(chosen)
        why += f"; n by AIC ({err.problem})"
    return chosen, n, [why]

"""Theta by least squares (Eq. 2), AIC (Eqs. 6-7) and the paper's l/n search.

Every number here comes from the small moment matrices of
:class:`cvatool.cva.WindowStats`; no data-sized array is touched.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import cva
from ._linalg import SingularCovarianceError, nested_residuals, single_blas_thread

Array = NDArray[np.float64]


@dataclass(frozen=True)
class SearchOptions:
    """Options of the l/n search (issue 4; NOTES 4, 9, 11, 12).

    Attributes
    ----------
    procedure : {"paper", "aic"}
        ``paper``: the paper's step 2 for l = 1, 2, ...; ``aic``: argmin AIC
        over the whole (l, n) grid.
    l_rule : {"smallest-sufficient", "min-aic", "n-stable"}
        Step 2(b) of the paper procedure.  ``smallest-sufficient`` (NOTES 12):
        go on while the AIC-best n sits at the top of its range, then take the
        smallest l whose range holds that n, with its AIC-best n.  ``min-aic``
        (literal): go on while the minimum AIC over n falls, then keep the
        previous l.  ``n-stable`` (ours): stop at the first l whose AIC-best n
        equals that of l + 1.
    threshold : float
        Step 2(a): stop at the first l where some n has log|R| below it, taking
        the smallest such n (NOTES 4).  In the units of y.
    windows : {"paired", "per-l"}
        ``paired`` (NOTES 11): search step l sees l and l + 1 on the windows
        valid at l + 1 (the aic grid: all l on those valid at l_max); the chosen
        model is refitted on all windows valid at its l.  ``per-l``: each l on
        its own windows.
    future_inputs : {"project", "keep"}
        Condition p and f on the future inputs before the SVD (NOTES 9,
        default) or keep the paper's text literally.
    l_max : int
        Largest l searched.
    l, n, k : int or None
        Fix l and/or n; k (default: k = l, NOTES 3).
    """

    procedure: Literal["paper", "aic"] = "paper"
    l_rule: Literal["smallest-sufficient", "min-aic", "n-stable"] = "smallest-sufficient"
    threshold: float = 0.0
    windows: Literal["paired", "per-l"] = "paired"
    future_inputs: Literal["project", "keep"] = "project"
    l_max: int = 6
    l: int | None = None
    n: int | None = None
    k: int | None = None

    def __post_init__(self) -> None:
        """Check the option values (``ValueError`` on a bad one)."""
        allowed = {"procedure": ("paper", "aic"),
                   "l_rule": ("smallest-sufficient", "min-aic", "n-stable"),
                   "windows": ("paired", "per-l"), "future_inputs": ("project", "keep")}
        for key, values in allowed.items():
            if getattr(self, key) not in values:
                raise ValueError(f"{key} must be one of {', '.join(values)}, "
                                 f"not {getattr(self, key)!r}")
        for key in ("l_max", "l", "n", "k"):
            v = getattr(self, key)
            if v is not None and (not isinstance(v, int) or v < 1):
                raise ValueError(f"{key} must be a positive integer, not {v!r}")

    def lags(self) -> list[int]:
        """The l values searched."""
        return [self.l] if self.l is not None else list(range(1, self.l_max + 1))

    def k_of(self, l: int) -> int:
        """The future horizon used with past horizon l."""
        return self.k if self.k is not None else l

    def horizons(self) -> tuple[int, int]:
        """``(l_max, k_max)`` the accumulation needs."""
        top = max(self.lags())
        return top, self.k_of(top)

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe form."""
        return asdict(self)


@dataclass(frozen=True)
class SearchRow:
    """One row of the search table (paper Tables 1-2)."""

    l: int
    k: int
    n: int
    log_det_R: float
    aic: float
    n_windows: int
    windows: str
    selected: bool = False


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


@dataclass(frozen=True)
class Identification:
    """The selected model with its diagnostics and the search table.

    ``estimator`` maps a past ``p(t)`` to ``mu(t) = estimator @ (p(t) - past_mean)``
    (Eq. 5); ``y_hat(t) = output_mean + C mu(t) + D (u(t) - input_mean)``.
    """

    l: int
    k: int
    n: int
    m: int
    q: int
    A: Array
    B: Array
    C: Array
    D: Array
    noise_covariance: Array
    log_det_R: float
    aic: float
    n_windows: int
    windows: str
    canonical_correlations: Array
    estimator: Array
    past_mean: Array
    input_mean: Array
    output_mean: Array
    output_variance: Array
    skipped_windows: int
    search: tuple[SearchRow, ...]
    options: SearchOptions
    notes: tuple[str, ...] = field(default=())


def n_params(n: int, q: int, m: int) -> int:
    """lambda(n) = n(2q + m) + qm + q(q+1)/2 (Eq. 7 with p = q, NOTES 1)."""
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
    cvatool._linalg.SingularCovarianceError
        If the regressors or R are singular.
    """
    r = cf.state_matrix.shape[0]
    # [mu_n(t+1); y(t); mu_n(t); u(t)] inside [mu_r(t+1); y(t); mu_r(t); u(t)].
    idx = np.r_[0:n, r:r + q, r + q:r + q + n, 2 * r + q:2 * r + q + m]
    h = cf.state_moments[np.ix_(idx, idx)]
    tgt, reg = slice(0, n + q), slice(n + q, 2 * n + q + m)
    try:
        theta = np.linalg.solve(h[reg, reg], h[reg, tgt]).T
    except np.linalg.LinAlgError as err:
        raise SingularCovarianceError(f"the regressors [mu(t); u(t)] at n={n}", 0, n + m) from err
    # R = Cov(y | mu_n, u) by elimination (no cancellation at high SNR).
    joint = h[np.ix_(np.r_[n + q:2 * n + q + m, n:n + q], np.r_[n + q:2 * n + q + m, n:n + q])]
    resid = nested_residuals(joint, n + m, rtol=0.0)
    if len(resid) <= n + m:
        raise SingularCovarianceError(f"the regressors [mu(t); u(t)] at n={n}", len(resid) - 1,
                                      n + m)
    r = resid[-1]
    sign, logdet = np.linalg.slogdet(r)
    if sign <= 0:
        raise SingularCovarianceError(f"the residual covariance R at n={n}", 0, q)
    count = cf.windows.count
    aic = count * logdet + 2 * n_params(n, q, m)  # Eq. 6
    return OrderFit(n, theta[:n, :n], theta[:n, n:], theta[n:, :n], theta[n:, n:], r,
                    float(logdet), float(aic))


def log_det_table(cf: cva.CanonicalFit, ns: Sequence[int], m: int,
                  q: int) -> tuple[list[tuple[int, float, float]], int | None]:
    """``(n, log|R|, AIC)`` for the orders in ``ns``, from one elimination.

    The y-rows of Eq. 2 regress ``y(t)`` on ``[u(t); mu_1(t); ...; mu_n(t)]``:
    order n's regressors are the first ``m + n`` of the largest order's, so
    every R comes from one Cholesky elimination of the covariance of ``[u(t);
    mu_r(t); y(t)]`` (:func:`cvatool._linalg.nested_residuals`).  R is the same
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
    cvatool._linalg.SingularCovarianceError
        If ``u(t)`` itself is collinear, or an R is singular.
    """
    r = cf.state_matrix.shape[0]
    idx = np.r_[2 * r + q:2 * r + q + m, r + q:2 * r + q, r:r + q]  # u(t), mu_r(t), y(t)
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


def identify(u: ArrayLike, y: ArrayLike, episode: ArrayLike | None = None,
             options: SearchOptions | None = None, *, agent: str = "agent",
             inputs: Sequence[str] | None = None,
             outputs: Sequence[str] | None = None) -> Identification:
    """Identify one agent from in-memory arrays (one accumulation, then :func:`search`).

    Parameters
    ----------
    u : array_like, shape (T, m)
        Inputs.
    y : array_like, shape (T, q)
        Outputs; NaN = not observed.
    episode : array_like of int, shape (T,), optional
        Episode of each row (default: one episode).
    options : SearchOptions, optional
    agent, inputs, outputs
        Names for error messages.
    """
    opts = options or SearchOptions()
    ua = np.asarray(u, dtype=np.float64)
    ua = ua.reshape(ua.shape[0], -1)
    ya = np.asarray(y, dtype=np.float64)
    ya = ya.reshape(ya.shape[0], -1)
    ep = np.zeros(ya.shape[0], np.int64) if episode is None else np.asarray(episode)
    big_l, big_k = opts.horizons()
    stats = cva.accumulate([(ep, ua, ya)], big_l, big_k)
    return search(stats, opts, agent=agent, inputs=inputs, outputs=outputs)


def search(stats: cva.WindowStats, options: SearchOptions | None = None, *,
           agent: str = "agent", inputs: Sequence[str] | None = None,
           outputs: Sequence[str] | None = None) -> Identification:
    """Run the l/n search on accumulated window statistics.

    Parameters
    ----------
    stats : WindowStats
        From :func:`cvatool.cva.accumulate` with ``l_max, k_max`` at least
        ``options.horizons()``.
    options : SearchOptions, optional
    agent, inputs, outputs
        Names used in error messages (defaults ``u.0``, ``y.0``, ...).

    Returns
    -------
    Identification

    Raises
    ------
    cvatool.errors.IdentificationError
        Degenerate data: a constant feature, collinear inputs, too few
        windows, an agent never observed, a singular covariance.
    """
    from ._search import run_search

    opts = options or SearchOptions()
    big_l, big_k = opts.horizons()
    if stats.l_max < big_l or stats.k_max < big_k:
        raise ValueError(f"stats cover l <= {stats.l_max}, k <= {stats.k_max}; "
                         f"the search needs l <= {big_l}, k <= {big_k}")
    names_u = list(inputs) if inputs is not None else [f"u.{i}" for i in range(stats.m)]
    names_y = list(outputs) if outputs is not None else [f"y.{i}" for i in range(stats.q)]
    with single_blas_thread():  # small matrices only: BLAS threads cost, never help
        return run_search(stats, opts, agent, names_u, names_y)


def identify_log(*args: Any, **kwargs: Any) -> Any:
    """See :func:`cvatool.identify.identify_log` (re-exported here)."""
    from .identify import identify_log as impl

    return impl(*args, **kwargs)

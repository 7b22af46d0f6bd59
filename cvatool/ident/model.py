"""The identified model: one type from the search to the file, the classifier and the learner.

:class:`Identification` is what the search returns for one agent: the
innovation-form model Theta = (A, B, C, D) of Eq. 2 with its noise covariance
R (Eq. 6), the state estimator of Eq. 5, the names of its columns, and the
diagnostics (canonical correlations, the search table, why the search
stopped).  :class:`Model` is the same plus where it came from (the log it was
identified from, the file it was read from and that file's sha256); the JSON
form (docs/contract.md, section 3) is read and written by :mod:`cvatool.io` only.

Eq. 5 lives here once, in :func:`past_states`: ``mu(t) = [I_n 0] U (p(t) -
past_mean)`` with the past ``p(t) = [u(t-1); ...; u(t-l); y(t-1); ...;
y(t-l)]``, evaluated lag by lag.  The one-step prediction is ``y_hat(t) =
output_mean + C mu(t) + D (u(t) - input_mean)`` (the y-rows of Eq. 2); its
residual's covariance on the fitted windows is ``noise_covariance``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .options import SearchOptions, SearchRow

__all__ = ["LAYOUT", "Identification", "Model", "estimate_states", "past_states", "predict"]

Array = NDArray[np.float64]
LAYOUT = "u(t-1..t-l),y(t-1..t-l)"
"""The order of the past vector p(t) the estimator's columns follow."""


@dataclass(frozen=True)
class Identification:
    """One agent's identified model with its diagnostics and the search table.

    Attributes
    ----------
    agent : str
    inputs, outputs : tuple of str
        Column names of u (m) and y (p).
    l, k, n : int
        Past and future horizons and state order.
    A, B, C, D : ndarray
        Theta of Eq. 3, shapes (n, n), (n, m), (p, n), (p, m).
    noise_covariance : ndarray, shape (p, p)
        R of Eq. 6 on the fitted windows.
    estimator : ndarray, shape (n, l(m+p))
        The n rows of ``[I_n 0] U`` (Eq. 5), columns in :data:`LAYOUT` order.
    past_mean : ndarray, shape (l(m+p),)
        Mean of p(t) over the fitted windows.
    input_mean, output_mean, output_variance : ndarray
        Over the fitted windows, shapes (m,), (p,), (p,).
    canonical_correlations : ndarray
        The singular values of Eq. 4 at the chosen l.
    n_samples : int
        Windows used, the paper's N - k - l + 1.
    log_det_R, aic : float
    windows : str
        The window set of the fit (``valid@l=<l>``).
    skipped_windows : int
        Windows inside an episode skipped because a value was not finite.
    search : tuple of SearchRow
        The search table (paper Tables 1-2); the refit of the chosen l last.
    options : SearchOptions or None
        The search options (None for a model file that does not record them).
    notes : tuple of str
        Why the search stopped where it did.
    """

    agent: str
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    l: int
    k: int
    n: int
    A: Array
    B: Array
    C: Array
    D: Array
    noise_covariance: Array
    estimator: Array
    past_mean: Array
    input_mean: Array
    output_mean: Array
    output_variance: Array
    canonical_correlations: Array
    n_samples: int
    log_det_R: float
    aic: float
    windows: str = ""
    skipped_windows: int = 0
    search: tuple[SearchRow, ...] = ()
    options: SearchOptions | None = None
    notes: tuple[str, ...] = ()

    @property
    def warnings(self) -> tuple[str, ...]:
        """What the search had to leave out, and why (its rows with a note): worth a warning."""
        return tuple(r.note for r in self.search if r.note)

    @property
    def m(self) -> int:
        """Input dimension."""
        return len(self.inputs)

    @property
    def p(self) -> int:
        """Output dimension (the paper's p = q)."""
        return len(self.outputs)

    @property
    def n_over_p(self) -> float:
        """The classification coordinate n/p (Figure 1)."""
        return self.n / self.p

    @property
    def output_std(self) -> Array:
        """Each feature's standard deviation over the fitted windows."""
        return np.sqrt(np.asarray(self.output_variance, dtype=np.float64))


@dataclass(frozen=True)
class Model(Identification):
    """An :class:`Identification` with where it came from.

    Attributes
    ----------
    source : str
        The log it was identified from.
    file : str
        The model file it was read from ("" when built in memory).
    sha256 : str
        The sha256 of that file's bytes ("" when built in memory).
    """

    source: str = "<memory>"
    file: str = ""
    sha256: str = ""

    @classmethod
    def of(cls, ident: Identification, source: str = "<memory>") -> Model:
        """The model of an identification, identified from ``source``."""
        if isinstance(ident, Model):
            return ident
        return cls(
            **{f.name: getattr(ident, f.name) for f in fields(Identification)}, source=source
        )


def past_states(
    model: Identification,
    u_lags: Sequence[Array | None],
    y_lags: Sequence[Array],
    n: int | None = None,
) -> Array:
    """Eq. 5 for a batch of past windows given lag by lag: ``mu = [I_n 0] U (p - past_mean)``.

    Parameters
    ----------
    model : Identification
    u_lags : sequence of l arrays (B, m), or None
        ``u_lags[j - 1]`` is ``u(t - j)``; None stands for the input at its
        mean (that block of ``p - past_mean`` is zero).
    y_lags : sequence of l arrays (B, p)
        ``y_lags[j - 1]`` is ``y(t - j)``.
    n : int, optional
        Keep the first ``n`` states (the most correlated); default all.

    Returns
    -------
    ndarray, shape (B, n)
        NaN where a value of the window is NaN.
    """
    m, p, l = model.m, model.p, model.l
    keep = model.n if n is None else n
    matrix, mean = model.estimator[:keep], model.past_mean
    rows = len(y_lags[0]) if l else 0
    out = np.zeros((rows, keep))
    for j in range(l):
        u_j, y_j = u_lags[j], y_lags[j]
        if u_j is not None and m:
            cols = slice(j * m, (j + 1) * m)
            out += (u_j - mean[cols]) @ matrix[:, cols].T
        cols = slice(l * m + j * p, l * m + (j + 1) * p)
        out += (y_j - mean[cols]) @ matrix[:, cols].T
    return out


def estimate_states(
    model: Identification, u: ArrayLike, y: ArrayLike, episode: ArrayLike | None = None
) -> Array:
    """The CVA state ``mu(t)`` (Eq. 5, :func:`past_states`) at every row of a log.

    Parameters
    ----------
    model : Identification
    u : array_like, shape (T, m)
    y : array_like, shape (T, p)
    episode : array_like of int, shape (T,), optional

    Returns
    -------
    ndarray, shape (T, n)
        NaN where rows ``t-l .. t-1`` are not all finite or ``t-l .. t`` not in one episode.
    """
    ya = np.asarray(y, dtype=np.float64).reshape(-1, model.p)
    rows = ya.shape[0]
    ua = np.asarray(u, dtype=np.float64).reshape(rows, model.m)
    ep = np.zeros(rows, np.int64) if episode is None else np.asarray(episode).reshape(-1)
    l = model.l
    mu = np.full((rows, model.n), np.nan)
    if rows > l:  # lagged views: no (T, l(m+p)) array is built
        mu[l:] = past_states(
            model,
            [ua[l - j : rows - j] for j in range(1, l + 1)],
            [ya[l - j : rows - j] for j in range(1, l + 1)],
        )
    finite = np.isfinite(ua).all(axis=1) & np.isfinite(ya).all(axis=1)
    bad = np.concatenate([[0], np.cumsum(~finite)])
    ok = np.zeros(rows, dtype=bool)
    ok[l:] = bad[l:rows] - bad[: rows - l] == 0  # rows t-l .. t-1 finite
    for j in range(1, l + 1):
        ok[j:] &= ep[j:] == ep[:-j]  # rows t-l .. t in one episode
    mu[~ok] = np.nan
    return mu


def predict(
    model: Identification, u: ArrayLike, y: ArrayLike, episode: ArrayLike | None = None
) -> Array:
    """One-step predictions ``y_hat(t) = output_mean + C mu(t) + D (u(t) - input_mean)``.

    Returns
    -------
    ndarray, shape (T, p)
        NaN where ``mu(t)`` or ``u(t)`` is not available.
    """
    ya = np.asarray(y, dtype=np.float64).reshape(-1, model.p)
    ua = np.asarray(u, dtype=np.float64).reshape(ya.shape[0], model.m)
    mu = estimate_states(model, ua, ya, episode)
    return np.asarray(
        model.output_mean + mu @ model.C.T + (ua - model.input_mean) @ model.D.T, dtype=np.float64
    )

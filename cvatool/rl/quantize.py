"""Quantization of continuous state vectors into bin codes, and the state index.

The paper ("Action and State spaces") cuts each element of the unit-covariance
CVA state at -2, -1, 1 and 2 into five cells::

    x < -2,   -2 <= x < -1,   -1 <= x < 1,   1 <= x < 2,   2 <= x

An exact edge value goes to the upper cell.  A NaN element (object not seen,
or a past window that is incomplete) gets the code :data:`LOST`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import NotFittedError, OptionError
from .config import PAPER_BINS

LOST: int = -1
"""Code of an element that is unobserved or whose past window is incomplete."""

CODE_DTYPE = np.int32


def quantize(x: ArrayLike, edges: Sequence[float] = PAPER_BINS) -> NDArray[np.int32]:
    """Cut every element of ``x`` at ``edges`` into cell codes ``0 .. len(edges)``.

    Parameters
    ----------
    x : array_like, any shape
        Values to quantize; NaN becomes :data:`LOST`.
    edges : sequence of float
        Strictly increasing cell edges; an exact edge value goes to the upper cell.

    Returns
    -------
    numpy.ndarray of int32, same shape as ``x``
        Cell codes, ``LOST`` (-1) where ``x`` is NaN.

    Examples
    --------
    >>> quantize([-2.5, -2.0, -1.0, 0.0, 1.0, 2.0, float("nan")]).tolist()
    [0, 1, 2, 2, 3, 4, -1]
    """
    arr = np.asarray(x, dtype=float)
    e = np.asarray(edges, dtype=float)
    if e.ndim != 1 or e.size == 0 or np.any(np.diff(e) <= 0):
        raise OptionError("bins", list(edges), "a non-empty increasing sequence of edges")
    codes = np.searchsorted(e, arr, side="right").astype(CODE_DTYPE)
    codes[np.isnan(arr)] = LOST
    return codes


class Standardizer:
    """Per-feature standardization ``(x - mean_) / std_`` estimated from data (NaN ignored).

    Used by the ``current`` state so that the paper's unit-variance bins apply
    to pixel features.

    Parameters
    ----------
    min_std : float
        Floor on a feature's standard deviation (a constant feature would
        otherwise divide by zero).
    """

    def __init__(self, min_std: float = 1e-9) -> None:
        self.min_std = min_std

    def fit(self, x: ArrayLike) -> Standardizer:
        """Estimate ``mean_`` and ``std_`` per column of ``x`` (n_samples, n_features)."""
        arr = np.asarray(x, dtype=float)
        if arr.ndim != 2:
            raise ValueError(f"x must be (n_samples, n_features), got shape {arr.shape}")
        finite = np.isfinite(arr)
        count = finite.sum(axis=0)
        if np.any(count < 2):
            bad = np.flatnonzero(count < 2).tolist()
            raise ValueError(f"features {bad} have fewer than 2 observed values")
        filled = np.where(finite, arr, 0.0)
        mean = filled.sum(axis=0) / count
        var = (np.where(finite, arr - mean, 0.0) ** 2).sum(axis=0) / (count - 1)
        self.mean_ = mean
        self.std_ = np.maximum(np.sqrt(var), self.min_std)
        return self

    def transform(self, x: ArrayLike) -> NDArray[np.float64]:
        """Standardize ``x`` (..., n_features) with the fitted means and deviations."""
        if not hasattr(self, "mean_"):
            raise NotFittedError("Standardizer is not fitted: call fit() first")
        out: NDArray[np.float64] = (np.asarray(x, dtype=float) - self.mean_) / self.std_
        return out


class StateIndex:
    """Dense integer ids for distinct code rows (the tabular state index).

    Rows of codes (n, d) are mapped to ids ``0, 1, ...`` in first-seen order.
    Lookups are vectorised over rows; new rows are added on demand.

    Parameters
    ----------
    n_dims : int
        Length ``d`` of a code row.
    """

    def __init__(self, n_dims: int) -> None:
        self.n_dims = n_dims
        self._ids: dict[bytes, int] = {}
        self._rows: list[NDArray[np.int32]] = []

    def __len__(self) -> int:
        return len(self._ids)

    def _keys(self, codes: ArrayLike) -> NDArray[np.void]:
        arr = np.ascontiguousarray(np.asarray(codes, dtype=CODE_DTYPE).reshape(-1, self.n_dims))
        return arr.view(np.dtype((np.void, arr.dtype.itemsize * self.n_dims))).ravel()

    def lookup(self, codes: ArrayLike, *, add: bool = True) -> NDArray[np.int64]:
        """Return the id of each row of ``codes`` (n, d); -1 for unknown rows unless ``add``."""
        keys = self._keys(codes)
        if keys.size == 0:
            return np.zeros(0, dtype=np.int64)
        uniq, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
        ids = np.empty(uniq.size, dtype=np.int64)
        for i in np.argsort(first, kind="stable").tolist():  # new ids in first-seen order
            key = uniq[i].tobytes()
            found = self._ids.get(key)
            if found is None and add:
                found = len(self._ids)
                self._ids[key] = found
                self._rows.append(np.frombuffer(key, dtype=CODE_DTYPE).copy())
            ids[i] = -1 if found is None else found
        return ids[inverse.ravel()]

    def rows(self) -> NDArray[np.int32]:
        """All known code rows in id order, shape (n_states, d)."""
        if not self._rows:
            return np.zeros((0, self.n_dims), dtype=CODE_DTYPE)
        return np.stack(self._rows)

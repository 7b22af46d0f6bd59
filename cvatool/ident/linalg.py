"""Small dense linear algebra helpers for the CVA engine (private).

Everything here works on the small covariance matrices of the search, never on
data-sized arrays.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import importlib
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import SingularCovarianceError

Array = NDArray[np.float64]

RCOND = 1e-11
"""Eigenvalues below ``RCOND * max eigenvalue`` make a covariance singular."""


def inv_sqrt_sym(s: Array, what: str = "covariance") -> Array:
    """Symmetric inverse square root ``S^{-1/2}`` of a symmetric positive definite matrix.

    Computed from the eigendecomposition ``S = V diag(w) V^T`` as
    ``V diag(w^{-1/2}) V^T`` (the symmetric root the paper's Eq. 4 uses).

    Parameters
    ----------
    s : ndarray, shape (d, d)
        Symmetric matrix (only its symmetric part is used).
    what : str
        Name of the matrix, for the error message.

    Returns
    -------
    ndarray, shape (d, d)
        The symmetric matrix ``S^{-1/2}``.

    Raises
    ------
    SingularCovarianceError
        If an eigenvalue is at most ``RCOND`` times the largest one.
    """
    sym = 0.5 * (s + s.T)
    w, v = np.linalg.eigh(sym)
    check_regular(w, what)
    out: Array = (v / np.sqrt(w)) @ v.T
    return out


def check_regular(eigenvalues: Array, what: str) -> None:
    """Raise :class:`SingularCovarianceError` unless all eigenvalues are clearly positive."""
    size = eigenvalues.shape[0]
    if size == 0:
        return
    top = float(eigenvalues.max())
    tol = RCOND * max(top, 0.0)
    rank = int(np.count_nonzero(eigenvalues > tol))
    if top <= 0.0 or rank < size:
        raise SingularCovarianceError(what, rank if top > 0.0 else 0, size)


def solve_sym(s: Array, b: Array, what: str = "covariance") -> Array:
    """Solve ``S X = B`` for symmetric positive definite ``S`` (checked regular)."""
    sym = 0.5 * (s + s.T)
    w, v = np.linalg.eigh(sym)
    check_regular(w, what)
    out: Array = v @ ((v.T @ b) / w[:, None])
    return out


def condition(s: Array, a: Array, c: Array, b: Array, what: str) -> Array:
    """Schur complement ``S - A C^{-1} B``: a covariance conditioned on another variable.

    Used for the covariances conditional on the future inputs (Larimore 1990;
    Katayama 2005, Sec. 10.6): ``S_xy|u = S_xy - S_xu S_uu^{-1} S_uy``.
    """
    return s - a @ solve_sym(c, b, what)


def nested_residuals(joint: Array, n_reg: int, rtol: float = 1e-10) -> list[Array]:
    """Residual covariances of the last variables after the first j regressors, j = 0, 1, ...

    Right-looking Cholesky elimination of ``joint`` (the covariance of
    ``[x_1; ...; x_n_reg; y]``): after eliminating ``x_1 .. x_j`` the trailing
    y-block is ``Cov(y | x_1..x_j)``, the residual covariance of the least
    squares of y on those regressors, obtained without the subtraction
    ``Syy - Syx Sxx^{-1} Sxy`` (so without its cancellation).

    Elimination stops at the first regressor whose variance given the
    previous ones is at most ``rtol`` times its own variance (collinear).

    Returns
    -------
    list of ndarray
        ``out[j]`` for ``j = 0 .. j_ok``, where ``j_ok <= n_reg`` regressors
        were eliminated.
    """
    s = 0.5 * (joint + joint.T)
    own = np.diag(s).copy()
    out = [s[n_reg:, n_reg:].copy()]
    for j in range(n_reg):
        piv = s[j, j]
        if not piv > rtol * own[j]:
            break
        col = s[j:, j] / np.sqrt(piv)
        s[j:, j:] -= np.outer(col, col)
        out.append(s[n_reg:, n_reg:].copy())
    return out


@functools.cache
def _thread_setters() -> tuple[Any, ...]:
    """OpenBLAS ``openblas_set_num_threads_local`` of numpy's (and a loaded scipy's) libraries.

    The function (OpenBLAS >= 0.3.27) sets the thread count for the calling
    thread only and returns the previous value.  Empty when not found.  scipy
    is not imported for this: its library counts only if it is already loaded.
    """
    found = []
    for pkg in ("numpy", "scipy"):
        if pkg != "numpy" and pkg not in sys.modules:
            continue
        try:
            root = Path(importlib.import_module(pkg).__file__ or "").parent.parent / f"{pkg}.libs"
        except ImportError:
            continue
        for lib in sorted(root.glob("libscipy_openblas*.so*")):
            try:
                fn = ctypes.CDLL(str(lib)).openblas_set_num_threads_local
            except (OSError, AttributeError):
                continue
            fn.argtypes, fn.restype = [ctypes.c_int], ctypes.c_int
            found.append(fn)
    return tuple(found)


@contextlib.contextmanager
def single_blas_thread() -> Iterator[None]:
    """Run BLAS/LAPACK single-threaded in this thread (the small-matrix phase of the search).

    The search makes a few hundred LAPACK calls on matrices of tens of rows;
    threads never help there, and on a busy machine each wake-up of a BLAS
    worker costs milliseconds.  A no-op where the OpenBLAS call is not found.
    """
    setters = _thread_setters()
    previous = [fn(1) for fn in setters]
    try:
        yield
    finally:
        for fn, old in zip(setters, previous, strict=True):
            fn(old)

"""A deliberately plain CVA implementation for the tests (no cvatool numerics).

Loops over windows build p(t), f(t) and the Eq. 2 terms one vector at a time;
covariances come from centred data matrices, inverse square roots from an SVD,
Theta from ``np.linalg.lstsq`` with an intercept.  Written from the paper's
text (Eqs. 1-7) and docs/notes.md (notes 4, 9, 11, 12), independently of
``cvatool/ident/`` (cva.py, aic.py, procedure.py).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np


def simulate(
    rng: np.random.Generator,
    n: int,
    m: int,
    q: int,
    steps: int,
    *,
    noise: float = 0.1,
    offset: float = 0.0,
) -> dict[str, np.ndarray]:
    """A random stable innovation-form system x+ = Ax + Bu + Ke, y = Cx + Du + e.

    Eigenvalues of A are real, spread in magnitude over [0.3, 0.9] with random signs.
    """
    mags = np.linspace(0.3, 0.9, n) if n > 1 else np.array([0.7])
    lam = mags * rng.choice([-1.0, 1.0], size=n)
    basis = rng.normal(size=(n, n)) + 3 * np.eye(n)
    a = basis @ np.diag(lam) @ np.linalg.inv(basis)
    b = rng.normal(size=(n, m))
    c = rng.normal(size=(q, n))
    d = 0.5 * rng.normal(size=(q, m))
    k = 0.3 * rng.normal(size=(n, q))
    u = rng.normal(size=(steps, m))
    e = noise * rng.normal(size=(steps, q))
    x = np.zeros(n)
    y = np.zeros((steps, q))
    for t in range(steps):
        y[t] = c @ x + d @ u[t] + e[t]
        x = a @ x + b @ u[t] + k @ e[t]
    return {"u": u, "y": y + offset, "eig": np.sort_complex(lam.astype(complex))}


def valid_windows(episode: np.ndarray, u: np.ndarray, y: np.ndarray, l: int, k: int) -> list[int]:
    """Anchors t whose rows t-l .. t+k-1 are in one episode and all finite."""
    out = []
    for t in range(l, len(episode) - k + 1):
        rows = range(t - l, t + k)
        same = all(episode[r] == episode[t] for r in rows)
        finite = all(np.all(np.isfinite(u[r])) and np.all(np.isfinite(y[r])) for r in rows)
        if same and finite:
            out.append(t)
    return out


def past(u: np.ndarray, y: np.ndarray, t: int, l: int) -> np.ndarray:
    """p(t) = [u(t-1); ...; u(t-l); y(t-1); ...; y(t-l)] (paper step 1)."""
    return np.concatenate([u[t - j] for j in range(1, l + 1)] + [y[t - j] for j in range(1, l + 1)])


def future(y: np.ndarray, t: int, k: int) -> np.ndarray:
    """f(t) = [y(t); ...; y(t+k-1)]."""
    return np.concatenate([y[t + j] for j in range(k)])


def _centre(a: np.ndarray) -> np.ndarray:
    out: np.ndarray = a - a.mean(axis=0)
    return out


def _inv_sqrt(s: np.ndarray) -> np.ndarray:
    uu, sv, _ = np.linalg.svd(s)
    out: np.ndarray = uu @ np.diag(sv**-0.5) @ uu.T
    return out


@dataclass
class RefFit:
    """Everything the tests compare for one (l, k, windows)."""

    correlations: np.ndarray
    U: np.ndarray
    past_mean: np.ndarray
    log_det_R: dict[int, float]
    aic: dict[int, float]
    mu: dict[int, np.ndarray]
    eps: dict[int, np.ndarray]
    count: int


def fit(
    u: np.ndarray,
    y: np.ndarray,
    ts: list[int],
    l: int,
    k: int,
    *,
    project: bool = True,
    ns: list[int] | None = None,
) -> RefFit:
    """CVA of p and f on the windows ``ts`` and Theta/R/AIC for each n."""
    m, q = u.shape[1], y.shape[1]
    pm = np.array([past(u, y, t, l) for t in ts])
    fm = np.array([future(y, t, k) for t in ts])
    ufm = np.array([np.concatenate([u[t + j] for j in range(k)]) for t in ts])
    p1 = np.array([past(u, y, t + 1, l) for t in ts])
    y0 = np.array([y[t] for t in ts])
    u0 = np.array([u[t] for t in ts])
    big_n = len(ts)
    pc, fc = _centre(pm), _centre(fm)
    if project:  # remove the least-squares effect of the future inputs (docs/notes.md, note 9)
        ufc = _centre(ufm)
        pc = pc - ufc @ np.linalg.lstsq(ufc, pc, rcond=None)[0]
        fc = fc - ufc @ np.linalg.lstsq(ufc, fc, rcond=None)[0]
    spp, sff, spf = pc.T @ pc / big_n, fc.T @ fc / big_n, pc.T @ fc / big_n
    wp = _inv_sqrt(spp)
    u_aux, s_aux, _ = np.linalg.svd(wp @ spf @ _inv_sqrt(sff))
    big_u = u_aux.T @ wp
    pbar = pm.mean(axis=0)
    top = min(l * (m + q), k * q)
    out = RefFit(s_aux[:top], big_u[:top], pbar, {}, {}, {}, {}, big_n)
    for n in ns or range(1, top + 1):
        mu = (pm - pbar) @ big_u[:n].T
        mu1 = (p1 - pbar) @ big_u[:n].T
        reg = np.column_stack([mu, u0, np.ones(big_n)])
        coef = np.linalg.lstsq(reg, np.column_stack([mu1, y0]), rcond=None)[0]
        eps = y0 - reg @ coef[:, n:]
        r = eps.T @ eps / big_n
        logdet = float(np.log(np.linalg.det(r)))
        lam = n * (2 * q + m) + q * m + q * (q + 1) / 2
        out.log_det_R[n] = logdet
        out.aic[n] = big_n * logdet + 2 * lam
        out.mu[n] = mu
        out.eps[n] = eps
    return out


def search(
    u: np.ndarray,
    y: np.ndarray,
    episode: np.ndarray,
    *,
    procedure: str = "paper",
    l_rule: str = "smallest-sufficient",
    windows: str = "paired",
    project: bool = True,
    l_max: int = 6,
    threshold: float = 0.0,
) -> tuple[list[tuple[Any, ...]], tuple[int, int]]:
    """The whole search, plainly.  Returns (rows, (l, n)).

    rows: (l, n, windows_l, log_det_R, aic, count) for every table the search used,
    the refit of the selected l on its own windows last.
    """
    m, q = u.shape[1], y.shape[1]
    top = {l: min(l * (m + q), l * q) for l in range(1, l_max + 1)}
    wins = {l: valid_windows(episode, u, y, l, l) for l in range(1, l_max + 1)}
    cache: dict[tuple[int, int], RefFit] = {}
    used: list[tuple[int, int]] = []

    def tab(l: int, lw: int) -> RefFit:
        if (l, lw) not in cache:
            cache[(l, lw)] = fit(u, y, wins[lw], l, l, project=project)
        if (l, lw) not in used:
            used.append((l, lw))
        return cache[(l, lw)]

    def best(f: RefFit) -> int:
        return min(f.aic, key=lambda n: (f.aic[n], n))

    paired = windows == "paired"
    sel: tuple[int, int] | None = None
    if procedure == "aic":
        grid = [
            (tab(l, l_max if paired else l).aic[n], l, n)
            for l in range(1, l_max + 1)
            for n in range(1, top[l] + 1)
        ]
        _, sel_l, sel_n = min(grid)
        sel = (sel_l, sel_n)
    else:
        for l in range(1, l_max + 1):
            lw = min(l + 1, l_max) if paired else l
            f = tab(l, lw)
            below = [n for n in sorted(f.log_det_R) if f.log_det_R[n] < threshold]
            if below:
                sel = (l, below[0])
                break
            nb = best(f)
            if l_rule == "smallest-sufficient":
                if nb == top[l] and l < l_max:
                    continue
                l2 = min(x for x in top if top[x] >= nb)
                sel = (l2, best(tab(l2, min(l2 + 1, l_max) if paired else l2)))
                break
            if l == l_max:
                sel = (l, nb)
                break
            g = tab(l + 1, lw if paired else l + 1)
            if l_rule == "min-aic" and min(g.aic.values()) >= min(f.aic.values()):
                sel = (l, nb)
                break
            if l_rule == "n-stable" and best(g) == nb:
                sel = (l, nb)
                break
    assert sel is not None
    tab(sel[0], sel[0])
    rows = [
        (l, n, lw, c.log_det_R[n], c.aic[n], c.count)
        for (l, lw) in used
        for c in [cache[(l, lw)]]
        for n in sorted(c.aic)
    ]
    return rows, sel

"""How sure is a class: the classification of every bootstrap replicate, summarised per agent.

Each replicate of :func:`cvatool.ident.bootstrap.bootstrap` (the log's
episodes drawn with replacement) gives an (l, n); it is classified with the
same rule and prototypes as the full fit (:func:`cvatool.classify.classify_points`).
:func:`summarize_bootstrap` gives, per agent, the share of the B replicates
in each class (and failed), the spread of l, n and n/p (mean, standard
deviation, range, the most frequent (l, n)), the spread of the
predictability, and the replicates' points of the plane for the plot (a
cloud and a covariance ellipse, :func:`cvatool.classify.plot.plot_classification`).
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..ident.bootstrap import AgentBootstrap
from .prototypes import CLASSES, DEFAULT_PROTOTYPES, MOVER_THRESHOLD_DB, Prototype
from .space import classify_points, predictability_db

__all__ = ["BootstrapSummary", "summarize_bootstrap"]


def _sd(x: NDArray[np.float64]) -> float:
    return float(np.std(x, ddof=1)) if x.shape[0] > 1 else math.nan


@dataclass(frozen=True)
class BootstrapSummary:
    """One agent's bootstrap: class shares and the spread of (l, n).

    Attributes
    ----------
    agent : str
    replicates, failed : int
        B, and the replicates whose search failed.
    shares : dict of str to float
        Share of the B replicates in each class (:data:`CLASSES`); with the
        failed share they sum to 1.
    mover_shares : dict of str to float
        Share of the B replicates that are active and ``predictable`` or
        ``unpredictable`` movers (classify's ``mover``).
    l_mean, l_sd, n_mean, n_sd, n_over_p_mean, n_over_p_sd : float
        Over the successful replicates (sd with ddof = 1; NaN below 2).
    l_range, n_range : (int, int)
        Smallest and largest l and n.
    mode : (int, int) or None
        The most frequent (l, n) (the smaller l, then n, on ties); ``mode_share``
        is its share of B.
    predictability_mean, predictability_sd : float
        dB, over the replicates where it is known.
    points : tuple of (n/p, l, count)
        The distinct points of the replicates, most frequent first.
    cov : ndarray, shape (2, 2)
        Covariance of (n/p, l) over the replicates (ddof = 1; zeros below 2).
    """

    agent: str
    replicates: int
    failed: int
    shares: dict[str, float]
    mover_shares: dict[str, float]
    l_mean: float
    l_sd: float
    n_mean: float
    n_sd: float
    n_over_p_mean: float
    n_over_p_sd: float
    l_range: tuple[int, int] | None
    n_range: tuple[int, int] | None
    mode: tuple[int, int] | None
    mode_share: float
    predictability_mean: float
    predictability_sd: float
    points: tuple[tuple[float, float, int], ...]
    cov: NDArray[np.float64]

    def fields(self) -> dict[str, Any]:
        """Flat ``bootstrap.*`` fields for a classification row (tables, JSON lines)."""
        out: dict[str, Any] = {
            "bootstrap.replicates": self.replicates,
            "bootstrap.failed": self.failed,
        }
        for c in CLASSES:
            out[f"bootstrap.share.{c}"] = self.shares[c]
        for k, v in self.mover_shares.items():
            out[f"bootstrap.share.{k}"] = v
        out.update(
            {
                "bootstrap.l_mean": self.l_mean,
                "bootstrap.l_sd": self.l_sd,
                "bootstrap.n_mean": self.n_mean,
                "bootstrap.n_sd": self.n_sd,
                "bootstrap.n_over_p_mean": self.n_over_p_mean,
                "bootstrap.n_over_p_sd": self.n_over_p_sd,
                "bootstrap.l_min": None if self.l_range is None else self.l_range[0],
                "bootstrap.l_max": None if self.l_range is None else self.l_range[1],
                "bootstrap.n_min": None if self.n_range is None else self.n_range[0],
                "bootstrap.n_max": None if self.n_range is None else self.n_range[1],
                "bootstrap.mode": None if self.mode is None else f"{self.mode[0]},{self.mode[1]}",
                "bootstrap.mode_share": self.mode_share,
                "bootstrap.predictability_mean": self.predictability_mean,
                "bootstrap.predictability_sd": self.predictability_sd,
            }
        )
        return out


def summarize_bootstrap(
    boot: AgentBootstrap,
    prototypes: Sequence[Prototype] = DEFAULT_PROTOTYPES,
    *,
    scale: tuple[float, float] = (1.0, 1.0),
    mover_threshold_db: float = MOVER_THRESHOLD_DB,
) -> BootstrapSummary:
    """Classify every replicate of one agent and summarise (see the module docstring)."""
    b = len(boot.fits)
    ok = [f for f in boot.fits if f is not None]
    shares = dict.fromkeys(CLASSES, 0.0)
    movers = {"predictable": 0.0, "unpredictable": 0.0}
    nan = math.nan
    if not ok:
        return BootstrapSummary(
            boot.agent,
            b,
            b,
            shares,
            movers,
            nan,
            nan,
            nan,
            nan,
            nan,
            nan,
            None,
            None,
            None,
            0.0,
            nan,
            nan,
            (),
            np.zeros((2, 2)),
        )
    ls = np.array([f.l for f in ok], dtype=np.float64)
    ns = np.array([f.n for f in ok], dtype=np.float64)
    nps = np.array([f.n / f.q for f in ok])
    index, _ = classify_points(np.column_stack([nps, ls]), prototypes, scale=scale)
    classes = [prototypes[int(i)].agent_class for i in index]
    pred = np.full(len(ok), nan)
    for i, f in enumerate(ok):
        per = predictability_db(f.output_variance, np.diag(f.noise_variance))
        if np.all(np.isfinite(per)):
            pred[i] = float(np.mean(per))
    cls_count = Counter(classes)
    shares = {c: cls_count[c] / b for c in CLASSES}
    mover_count = Counter(
        "predictable" if p >= mover_threshold_db else "unpredictable"
        for c, p in zip(classes, pred, strict=True)
        if c == "active" and math.isfinite(p)
    )
    movers = {k: mover_count[k] / b for k in movers}
    counts = Counter(zip((f.l for f in ok), (f.n for f in ok), strict=True))
    mode, top = min(counts.items(), key=lambda kv: (-kv[1], kv[0]))
    pts = Counter(zip(nps.tolist(), ls.tolist(), strict=True))
    points = tuple((x, y, c) for (x, y), c in sorted(pts.items(), key=lambda kv: (-kv[1], kv[0])))
    cov = np.cov(np.vstack([nps, ls])) if len(ok) > 1 else np.zeros((2, 2))
    known = pred[np.isfinite(pred)]
    return BootstrapSummary(
        boot.agent,
        b,
        b - len(ok),
        shares,
        movers,
        float(ls.mean()),
        _sd(ls),
        float(ns.mean()),
        _sd(ns),
        float(nps.mean()),
        _sd(nps),
        (int(ls.min()), int(ls.max())),
        (int(ns.min()), int(ns.max())),
        (int(mode[0]), int(mode[1])),
        top / b,
        float(known.mean()) if known.size else nan,
        _sd(known),
        points,
        np.asarray(cov, dtype=np.float64).reshape(2, 2),
    )

"""Classify identified agents in the space (n/p, l) by the nearest prototype.

The paper (section "Classify Agents in an Environment", Figure 1) places every
identified agent at the point (n/p, l) of its model: the state dimension per
output feature and the lag.  Stationary agents (goal, line) sit low and left,
the passive ball higher, and an active opponent high and right.  This module
turns that picture into a rule.

Rule
----
Each agent is given the class (``stationary`` | ``passive`` | ``active``,
docs/contract.md, section 4) of its nearest *prototype*, a labelled point of the
plane.

* Metric: the scaled Euclidean distance
  ``d = sqrt(((x - x0) / sx)**2 + ((y - y0) / sy)**2)`` with ``x = n/p``,
  ``y = l`` and ``scale = (sx, sy)``, by default ``(1, 1)`` (plain Euclidean:
  one unit of n/p weighs as much as one step of lag).  The class regions are
  the Voronoi cells of the prototypes under this metric.
* Ties: distances within ``TIE_TOLERANCE`` (relative, plus ``1e-12``
  absolute) of the smallest count as equal.  Among tied prototypes the
  *simpler* class wins (``stationary`` before ``passive`` before ``active``:
  no more complexity is claimed than the evidence shows), and within one class
  the prototype listed first.  The rule is deterministic and depends only on
  the prototype list, never on dictionary or hash order.

Predictability
--------------
For a model with output feature variances ``var_i`` (the model file's
``output_variance``, over the windows used) and one-step prediction error
covariance ``R`` (``noise_covariance``), the per-feature predictability is
``10 log10(var_i / R_ii)`` dB, how far the one-step prediction error lies
below the feature's own variance; ``predictability`` is its mean over the p
features (0 dB: no better than predicting the mean; 20 dB: the error's
variance is 1 % of the feature's).  ``prediction_error.<column>`` is the
one-step RMS prediction error ``sqrt(R_ii)`` in the units of y (pixels).

Within ``active``, ``mover`` is ``"predictable"`` (the paper's forward-left
and forward-right opponents) when ``predictability >= mover_threshold_db``
(default :data:`MOVER_THRESHOLD_DB`), else ``"unpredictable"`` (random walk);
it is ``None`` for the other classes and when the predictability is unknown.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from ..errors import OptionError
from ..ident.model import Identification
from .prototypes import (
    CLASSES,
    DEFAULT_PROTOTYPES,
    MOVER_THRESHOLD_DB,
    TIE_TOLERANCE,
    Prototype,
)

__all__ = [
    "MOVER_THRESHOLD_DB",
    "TIE_TOLERANCE",
    "classify_model",
    "classify_models",
    "classify_point",
    "classify_points",
    "predictability_db",
]

ModelLike = Identification | Mapping[str, Any]
"""A model (``Identification`` or ``Model``), or its JSON (docs/contract.md, section 3)."""


def _check_scale(scale: tuple[float, float]) -> tuple[float, float]:
    sx, sy = float(scale[0]), float(scale[1])
    if not (sx > 0 and sy > 0 and math.isfinite(sx) and math.isfinite(sy)):
        raise OptionError("scale", scale, "two positive finite numbers")
    return sx, sy


def classify_points(
    points: npt.ArrayLike,
    prototypes: Sequence[Prototype] = DEFAULT_PROTOTYPES,
    *,
    scale: tuple[float, float] = (1.0, 1.0),
) -> tuple[npt.NDArray[np.intp], npt.NDArray[np.float64]]:
    """Nearest prototype of each point, with the documented tie rule.

    Parameters
    ----------
    points : array_like, shape (N, 2)
        Rows ``(n/p, l)``.
    prototypes : sequence of Prototype
        At least one.
    scale : (float, float)
        Divisors ``(sx, sy)`` of the two coordinates in the distance.

    Returns
    -------
    index : ndarray of intp, shape (N,)
        Index into ``prototypes`` of each point's prototype.
    distance : ndarray of float64, shape (N,)
        The scaled distance to it.
    """
    if len(prototypes) == 0:
        raise OptionError("prototypes", prototypes, "at least one prototype")
    sx, sy = _check_scale(scale)
    xy = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if not np.all(np.isfinite(xy)):
        raise OptionError("points", "non-finite", "finite (n/p, l) points", "points must be finite")
    proto = np.array([[p.n_over_p, p.l] for p in prototypes], dtype=np.float64)
    dx = (xy[:, None, 0] - proto[None, :, 0]) / sx
    dy = (xy[:, None, 1] - proto[None, :, 1]) / sy
    dist = np.hypot(dx, dy)  # (N, P)
    dmin = dist.min(axis=1, keepdims=True)
    tied = dist <= dmin + TIE_TOLERANCE * dmin + 1e-12
    # Tie order: class rank first, then list position.
    order = sorted(
        range(len(prototypes)),
        key=lambda i: (CLASSES.index(prototypes[i].agent_class), i),
    )
    order_arr = np.array(order, dtype=np.intp)
    first = np.argmax(tied[:, order_arr], axis=1)  # first tied prototype in tie order
    index = order_arr[first]
    return index, dist[np.arange(len(xy)), index]


def classify_point(
    n_over_p: float,
    l: float,
    prototypes: Sequence[Prototype] = DEFAULT_PROTOTYPES,
    *,
    scale: tuple[float, float] = (1.0, 1.0),
) -> tuple[Prototype, float]:
    """The nearest prototype of one point ``(n/p, l)`` and its distance.

    Examples
    --------
    >>> proto, d = classify_point(2.0, 2.0)
    >>> proto.agent_class, d
    ('passive', 0.0)
    """
    index, dist = classify_points([[n_over_p, l]], prototypes, scale=scale)
    return prototypes[int(index[0])], float(dist[0])


def predictability_db(
    output_variance: npt.ArrayLike, noise_covariance: npt.ArrayLike
) -> npt.NDArray[np.float64]:
    """Per-feature predictability ``10 log10(var_i / R_ii)`` in dB.

    A feature with zero prediction error gets ``+inf``; one with a
    non-positive variance gets ``nan``.

    Examples
    --------
    >>> predictability_db([100.0, 4.0], [[1.0, 0.0], [0.0, 4.0]]).tolist()
    [20.0, 0.0]
    """
    var = np.asarray(output_variance, dtype=np.float64)
    r_diag = np.diag(np.asarray(noise_covariance, dtype=np.float64))
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(var > 0, var / r_diag, np.nan)
        return np.asarray(10.0 * np.log10(ratio), dtype=np.float64)


def _log_det(r: npt.NDArray[np.float64]) -> float:
    sign, logdet = np.linalg.slogdet(r)
    return float(logdet) if sign > 0 else float("-inf") if sign == 0 else float("nan")


def classify_model(
    model: ModelLike,
    prototypes: Sequence[Prototype] = DEFAULT_PROTOTYPES,
    *,
    scale: tuple[float, float] = (1.0, 1.0),
    mover_threshold_db: float = MOVER_THRESHOLD_DB,
    source: str | Path | None = None,
) -> dict[str, Any]:
    """One classification row (docs/contract.md, section 4, plus extras) for one model.

    Parameters
    ----------
    model : Identification, Model or mapping
        A model, or its JSON object (docs/contract.md, section 3; checked by the one model
        loader, :func:`cvatool.io.model_from_dict`).
    prototypes, scale
        As in :func:`classify_points`.
    mover_threshold_db : float
        Predictability (dB) at or above which an ``active`` agent is a
        ``"predictable"`` mover.
    source : str or Path, optional
        Where the model came from (a model file or log), for error messages;
        when given, the row also has a ``source`` field.

    Returns
    -------
    dict
        ``agent, l, n, p, n_over_p, class`` (docs/contract.md, section 4), then
        ``prototype``
        (name of the nearest prototype), ``distance``, ``mover``,
        ``log_det_R``, ``predictability`` (dB, ``None`` without
        ``output_variance``) and ``prediction_error.<column>`` (RMS, units of
        y) for each output column; ``source`` last when given.

    Raises
    ------
    ModelError
        If the JSON object is not a valid model (docs/contract.md, section 3).
    """
    if not isinstance(model, Identification):
        from ..io import model_from_dict

        model = model_from_dict(model, "<memory>" if source is None else str(source))
    n, p, lag = model.n, model.p, model.l
    n_over_p = n / p
    proto, dist = classify_point(n_over_p, lag, prototypes, scale=scale)
    r = np.asarray(model.noise_covariance, dtype=np.float64)
    log_det = model.log_det_R if math.isfinite(model.log_det_R) else _log_det(r)
    predictability: float | None = None
    per_feature = predictability_db(model.output_variance, r)
    if np.all(np.isfinite(per_feature)):  # no variance (NaN), zero error or variance: unknown
        predictability = float(np.mean(per_feature))
    mover: str | None = None
    if proto.agent_class == "active" and predictability is not None:
        mover = "predictable" if predictability >= mover_threshold_db else "unpredictable"
    row: dict[str, Any] = {
        "agent": model.agent,
        "l": lag,
        "n": n,
        "p": p,
        "n_over_p": n_over_p,
        "class": proto.agent_class,
        "prototype": proto.name,
        "distance": dist,
        "mover": mover,
        "log_det_R": log_det,
        "predictability": predictability,
    }
    rms = np.sqrt(np.clip(np.diag(r), 0.0, None))
    for column, e in zip(model.outputs, rms, strict=True):
        row[f"prediction_error.{column}"] = float(e)
    if source is not None:
        row["source"] = str(source)
    return row


def classify_models(
    models: Iterable[ModelLike],
    prototypes: Sequence[Prototype] = DEFAULT_PROTOTYPES,
    *,
    scale: tuple[float, float] = (1.0, 1.0),
    mover_threshold_db: float = MOVER_THRESHOLD_DB,
) -> list[dict[str, Any]]:
    """Classification rows of several models, in order (see :func:`classify_model`)."""
    return [
        classify_model(m, prototypes, scale=scale, mover_threshold_db=mover_threshold_db)
        for m in models
    ]

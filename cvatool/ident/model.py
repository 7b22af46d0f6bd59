"""The identified model (CONTRACT section 3): dataclass, JSON form, states and predictions.

``mu(t) = estimator @ (p(t) - past_mean)`` (paper Eq. 5) with the past
``p(t) = [u(t-1); ...; u(t-l); y(t-1); ...; y(t-l)]``, and the one-step
prediction ``y_hat(t) = output_mean + C mu(t) + D (u(t) - input_mean)`` (the
y-rows of Eq. 2); ``y(t) - y_hat(t)`` is the residual whose covariance is
``noise_covariance`` (R of Eq. 6) on the fitted windows.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..contract import CONTRACT_VERSION
from ..errors import ModelError
from .options import SearchOptions, SearchRow

Array = NDArray[np.float64]
LAYOUT = "u(t-1..t-l),y(t-1..t-l)"
REQUIRED = ("contract", "agent", "inputs", "outputs", "m", "p", "l", "k", "n", "n_over_p",
            "n_samples", "theta", "noise_covariance", "estimator", "canonical_correlations",
            "search")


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


@dataclass(frozen=True)
class Model:
    """One agent's identified innovation-form model (CONTRACT 3 plus DESIGN.md extras).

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
        The n rows of ``[I_n 0] U`` (Eq. 5).
    past_mean : ndarray, shape (l(m+p),)
    input_mean, output_mean, output_variance : ndarray
        Over the fitted windows, shapes (m,), (p,), (p,).
    canonical_correlations : ndarray
    n_samples : int
        Windows used, the paper's N - k - l + 1.
    log_det_R, aic : float
    search : tuple of dict
        Rows ``{l, k, n, log_det_R, aic, n_windows, windows, selected}``.
    skipped_windows : int
        Windows inside an episode skipped because a value was not finite.
    options : dict
        The search options.
    source : str
        The log the model was identified from.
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
    search: tuple[dict[str, Any], ...] = ()
    skipped_windows: int = 0
    options: dict[str, Any] = field(default_factory=dict)
    source: str = "<memory>"
    notes: tuple[str, ...] = ()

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

    @classmethod
    def from_identification(cls, ident: Identification, agent: str, inputs: Sequence[str],
                            outputs: Sequence[str], source: str = "<memory>") -> Model:
        """Build a model from a :class:`cvatool.ident.model.Identification`.

        Raises
        ------
        ValueError
            If the numbers of names do not match the identification's m and q.
        """
        if len(inputs) != ident.m or len(outputs) != ident.q:
            raise ValueError(f"{len(inputs)} inputs and {len(outputs)} outputs named for a model "
                             f"with m={ident.m}, p={ident.q}")
        rows = tuple({"l": r.l, "k": r.k, "n": r.n, "log_det_R": r.log_det_R, "aic": r.aic,
                      "n_windows": r.n_windows, "windows": r.windows, "selected": r.selected}
                     for r in ident.search)
        return cls(agent=agent, inputs=tuple(inputs), outputs=tuple(outputs), l=ident.l,
                   k=ident.k, n=ident.n, A=ident.A, B=ident.B, C=ident.C, D=ident.D,
                   noise_covariance=ident.noise_covariance, estimator=ident.estimator,
                   past_mean=ident.past_mean, input_mean=ident.input_mean,
                   output_mean=ident.output_mean, output_variance=ident.output_variance,
                   canonical_correlations=ident.canonical_correlations,
                   n_samples=ident.n_windows, log_det_R=ident.log_det_R, aic=ident.aic,
                   search=rows, skipped_windows=ident.skipped_windows,
                   options=ident.options.to_dict(), source=source, notes=tuple(ident.notes))

    def to_dict(self) -> dict[str, Any]:
        """The CONTRACT 3 JSON document (plain Python types; non-finite numbers as null)."""
        return {
            "contract": CONTRACT_VERSION, "agent": self.agent, "inputs": list(self.inputs),
            "outputs": list(self.outputs), "m": self.m, "p": self.p, "l": self.l, "k": self.k,
            "n": self.n, "n_over_p": self.n_over_p, "n_samples": self.n_samples,
            "theta": {name: _json(getattr(self, name)) for name in ("A", "B", "C", "D")},
            "noise_covariance": _json(self.noise_covariance),
            "estimator": {"matrix": _json(self.estimator), "past_mean": _json(self.past_mean),
                          "layout": LAYOUT},
            "canonical_correlations": _json(self.canonical_correlations),
            "search": [{key: _json(v) for key, v in row.items()} for row in self.search],
            "log_det_R": _json(self.log_det_R), "aic": _json(self.aic),
            "input_mean": _json(self.input_mean), "output_mean": _json(self.output_mean),
            "output_variance": _json(self.output_variance),
            "skipped_windows": self.skipped_windows, "options": _json(self.options),
            "source": self.source, "notes": list(self.notes),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any], source: str = "<memory>") -> Model:
        """Read the JSON document (inverse of :meth:`to_dict`).

        Raises
        ------
        ModelError
            Wrong contract version, a missing key, or inconsistent shapes.
        """
        if not isinstance(d, dict):
            raise ModelError(source, "a model file must hold a JSON object")
        version = d.get("contract")
        if version != CONTRACT_VERSION:
            raise ModelError(source, f"contract version {version!r} is not supported "
                                     f"(expected {CONTRACT_VERSION!r})")
        for key in REQUIRED:
            if key not in d:
                raise ModelError(source, f"missing key {key!r}")
        theta, est = d["theta"], d["estimator"]
        for key in ("A", "B", "C", "D"):
            if key not in theta:
                raise ModelError(source, f"missing key 'theta.{key}'")
        for key in ("matrix", "past_mean"):
            if key not in est:
                raise ModelError(source, f"missing key 'estimator.{key}'")
        m, p, n, l = len(d["inputs"]), len(d["outputs"]), int(d["n"]), int(d["l"])
        mats = {key: _arr(theta[key], shape) for key, shape in
                (("A", (n, n)), ("B", (n, m)), ("C", (p, n)), ("D", (p, m)))}
        arrays = {"noise_covariance": _arr(d["noise_covariance"], (p, p)),
                  "estimator": _arr(est["matrix"], (n, l * (m + p))),
                  "past_mean": _arr(est["past_mean"], (l * (m + p),)),
                  "input_mean": _arr(d.get("input_mean", [0.0] * m), (m,)),
                  "output_mean": _arr(d.get("output_mean", [0.0] * p), (p,)),
                  "output_variance": _arr(d.get("output_variance", [math.nan] * p), (p,))}
        for key, value in {**mats, **arrays}.items():
            if value is None:
                raise ModelError(source, f"{key!r} has the wrong shape for m={m}, p={p}, "
                                         f"n={n}, l={l}")
        if int(d["m"]) != m or int(d["p"]) != p:
            raise ModelError(source, "'m' and 'p' do not match 'inputs' and 'outputs'")
        return cls(agent=str(d["agent"]), inputs=tuple(d["inputs"]), outputs=tuple(d["outputs"]),
                   l=l, k=int(d["k"]), n=n, **mats, **arrays,  # type: ignore[arg-type]
                   canonical_correlations=np.asarray(d["canonical_correlations"], float),
                   n_samples=int(d["n_samples"]), log_det_R=_num(d.get("log_det_R")),
                   aic=_num(d.get("aic")), search=tuple(d["search"]),
                   skipped_windows=int(d.get("skipped_windows", 0)),
                   options=dict(d.get("options", {})), source=str(d.get("source", source)),
                   notes=tuple(d.get("notes", ())))


def load_model(path: str | Path) -> Model:
    """Read a model JSON file.

    Raises
    ------
    ModelError
        If the file cannot be read or parsed, or is not a valid model.
    """
    try:
        doc = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as err:
        raise ModelError(path, f"cannot read: {err}") from err
    except json.JSONDecodeError as err:
        raise ModelError(path, f"not JSON: {err}") from err
    return Model.from_dict(doc, str(path))


def estimate_states(model: Model, u: ArrayLike, y: ArrayLike,
                    episode: ArrayLike | None = None) -> Array:
    """The CVA state ``mu(t) = estimator (p(t) - past_mean)`` at every row (Eq. 5).

    Parameters
    ----------
    model : Model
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
    m, p, l = model.m, model.p, model.l
    # mu(t) = sum_j M_u,j u(t-j) + M_y,j y(t-j) - M past_mean, lag by lag (no (T, l(m+p)) array).
    mu = np.full((rows, model.n), np.nan)
    if rows > l:
        acc = np.zeros((rows - l, model.n)) - model.estimator @ model.past_mean
        for j in range(1, l + 1):
            mu_u = model.estimator[:, (j - 1) * m:j * m]
            mu_y = model.estimator[:, l * m + (j - 1) * p:l * m + j * p]
            acc += ua[l - j:rows - j] @ mu_u.T + ya[l - j:rows - j] @ mu_y.T
        mu[l:] = acc
    finite = np.isfinite(ua).all(axis=1) & np.isfinite(ya).all(axis=1)
    bad = np.concatenate([[0], np.cumsum(~finite)])
    ok = np.zeros(rows, dtype=bool)
    ok[l:] = bad[l:rows] - bad[:rows - l] == 0  # rows t-l .. t-1 finite
    for j in range(1, l + 1):
        ok[j:] &= ep[j:] == ep[:-j]  # rows t-l .. t in one episode
    mu[~ok] = np.nan
    return mu


def predict(model: Model, u: ArrayLike, y: ArrayLike,
            episode: ArrayLike | None = None) -> Array:
    """One-step predictions ``y_hat(t) = output_mean + C mu(t) + D (u(t) - input_mean)``.

    Returns
    -------
    ndarray, shape (T, p)
        NaN where ``mu(t)`` or ``u(t)`` is not available.
    """
    ya = np.asarray(y, dtype=np.float64).reshape(-1, model.p)
    ua = np.asarray(u, dtype=np.float64).reshape(ya.shape[0], model.m)
    mu = estimate_states(model, ua, ya, episode)
    return model.output_mean + mu @ model.C.T + (ua - model.input_mean) @ model.D.T


def _json(v: Any) -> Any:
    """Plain JSON types: lists for arrays, ``None`` for non-finite floats."""
    if isinstance(v, np.ndarray):
        return _json(v.tolist())
    if isinstance(v, dict):
        return {str(key): _json(x) for key, x in v.items()}
    if isinstance(v, list | tuple):
        return [_json(x) for x in v]
    if isinstance(v, np.bool_ | bool):
        return bool(v)
    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, float | np.floating):
        return float(v) if math.isfinite(v) else None
    return v


def _num(v: Any) -> float:
    return math.nan if v is None else float(v)


def _arr(v: Any, shape: tuple[int, ...]) -> Array | None:
    try:
        a = np.array(v, dtype=np.float64)  # null -> nan
    except (TypeError, ValueError):
        return None
    if a.size == 0 and math.prod(shape) == 0:
        return a.reshape(shape)
    return a if a.shape == shape else None

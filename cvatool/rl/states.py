"""State encoders: from observations and past inputs to quantized state codes.

Three kinds (``--state``):

``cva``
    For each agent of the task, mu(t) from its identified model applied to the
    running past window (paper Eq. 5), each element cut at the paper's bins
    (mu has unit covariance).  An agent whose window is incomplete (episode
    start, or a NaN feature in the window) gets :data:`~.quantize.LOST`.
``current``
    The same agents' current features, standardized with means and standard
    deviations estimated from data, cut at the same bins (Table 4's
    "current position" row).
``discrete``
    The ``y.*`` columns already hold integer state labels.

Every encoder works on the same windows, built either from a whole log
(:meth:`StateEncoder.encode_log`) or online from batched environments
(:class:`cvatool.rl.stream.StateStream`), so both give identical codes for identical data.
Windows: ``Y[:, j] = y(t - j)`` for ``j = 0..H`` and ``U[:, j] = u(t - 1 - j)``
for ``j = 0..H-1``; ``n_hist`` counts the frames of the episode up to ``t``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import OptionError
from ..ident.model import Identification, past_states
from .config import PAPER_BINS
from .memory import remember_log
from .quantize import CODE_DTYPE, LOST, Standardizer, quantize


class StateEncoder(ABC):
    """Maps windows of past inputs and observations to integer code rows."""

    kind: str = ""
    history: int = 0
    obs_columns: tuple[str, ...] = ()
    input_columns: tuple[str, ...] = ()
    remember_lost: bool = False

    @property
    def groups(self) -> list[slice]:
        """Code columns of each agent (consecutive ``s.<agent>.*`` columns)."""
        agents = [c.split(".")[1] for c in self.state_columns]
        cuts = [0] + [i for i in range(1, len(agents)) if agents[i] != agents[i - 1]]
        return [slice(a, b) for a, b in zip(cuts, [*cuts[1:], len(agents)], strict=True)]

    @property
    def state_columns(self) -> list[str]:
        """Names of the code columns (the Q-table's state columns).

        By default one per observation column: ``s.<agent>.<feature>`` for
        ``y.<agent>.<feature>``.
        """
        return ["s." + c.split(".", 1)[1] for c in self.obs_columns]

    @abstractmethod
    def encode(
        self, u_hist: NDArray[np.float64], y_hist: NDArray[np.float64], n_hist: NDArray[np.int64]
    ) -> NDArray[np.int32]:
        """Codes (B, d) from ``u_hist`` (B, H, m), ``y_hist`` (B, H+1, F) and ``n_hist`` (B,)."""

    @abstractmethod
    def to_dict(self) -> dict[str, Any]:
        """JSON-able configuration (Q-table metadata) that :func:`encoder_from_dict` reads."""

    def column_index(self, names: Sequence[str]) -> NDArray[np.int64]:
        """Positions of :attr:`obs_columns` in ``names``; ``KeyError`` lists the missing ones."""
        pos = {c: i for i, c in enumerate(names)}
        missing = [c for c in self.obs_columns if c not in pos]
        if missing:
            raise KeyError(f"missing columns {missing}")
        return np.array([pos[c] for c in self.obs_columns], dtype=np.int64)

    def encode_log(self, u: ArrayLike, y: ArrayLike, episode: ArrayLike) -> NDArray[np.int32]:
        """Codes (T, d) of every row of a log (rows of one episode contiguous, in time order).

        Parameters
        ----------
        u : array_like, (T, m)
            Inputs in :attr:`input_columns` order (may be (T, 0) when unused).
        y : array_like, (T, F)
            Observations in :attr:`obs_columns` order.
        episode : array_like of int, (T,)
        """
        uu = np.asarray(u, dtype=float).reshape(len(np.asarray(episode)), -1)
        yy = np.asarray(y, dtype=float)
        ep = np.asarray(episode)
        t = yy.shape[0]
        h = self.history
        starts = np.ones(t, dtype=bool)
        starts[1:] = ep[1:] != ep[:-1]
        first = np.flatnonzero(starts)
        n_hist = np.arange(t) - first[np.cumsum(starts) - 1] + 1
        y_hist = np.full((t, h + 1, yy.shape[1]), np.nan)
        u_hist = np.full((t, h, uu.shape[1]), np.nan)
        for j in range(h + 1):
            y_hist[j:, j] = yy[: t - j]
        for j in range(h):
            u_hist[j + 1 :, j] = uu[: t - j - 1]
        codes = self.encode(u_hist, y_hist, n_hist)
        return remember_log(codes, self.groups, ep) if self.remember_lost else codes


class CVAEncoder(StateEncoder):
    """The CVA state: quantized mu of each agent's identified model.

    Parameters
    ----------
    models : sequence of Identification
        One per agent, in state order (:class:`cvatool.ident.model.Model`).
    bins : sequence of float
        Cell edges for each (unit-variance) element of mu.
    use_current_frame : bool
        False (the paper's mu(t)): the window is u(t-1..t-l), y(t-1..t-l), so
        the newest frame y(t) is not used.  True: mu(t+1) from the window
        u(t..t-l+1), y(t..t-l+1) with the not-yet-chosen u(t) at its mean:
        the state of the newest frame before the action (docs/notes.md,
        note 13: mu(t) lags by one frame).
    inputs_at_mean : bool
        True: every input slot of the window is set to its mean, so that mu
        depends on the observations only.  With the inputs in the window, the
        action just chosen enters mu at the next tick, the quantized state
        changes because of the action itself, and every hold ends after one
        tick (the action persistence of the paper never takes effect).
    remember_lost : bool
        A lost agent keeps (recoded) the cells where it was last seen
        (:mod:`cvatool.rl.memory`).
    dims : mapping of str to int, optional
        Keep the first ``dims[agent]`` states of an agent (the most
        correlated); default all ``n``.
    """

    kind = "cva"

    def __init__(
        self,
        models: Sequence[Identification],
        bins: Sequence[float] = PAPER_BINS,
        use_current_frame: bool = False,
        inputs_at_mean: bool = False,
        remember_lost: bool = False,
        dims: Mapping[str, int] | None = None,
    ) -> None:
        self.remember_lost = remember_lost
        self.models = list(models)
        self.bins = tuple(float(b) for b in bins)
        self.use_current_frame = use_current_frame
        self.inputs_at_mean = inputs_at_mean
        if not self.models:
            raise OptionError("models", "none", "at least one model (the cva state)")
        unknown = sorted(set(dims or {}) - {e.agent for e in self.models})
        if unknown:
            raise OptionError(
                "dims",
                unknown,
                [e.agent for e in self.models],
                f"names agents {unknown} that are not in the state",
            )
        self.dims = [min(int((dims or {}).get(e.agent, e.n)), e.n) for e in self.models]
        for e, k in zip(self.models, self.dims, strict=True):
            if k < 1:
                raise OptionError(
                    "dims", k, f"1..{e.n}", f"agent {e.agent!r} has {e.n} states; cannot keep {k}"
                )
        self.input_columns = self.models[0].inputs
        cols: dict[str, None] = {}
        for e in self.models:
            cols.update(dict.fromkeys(e.outputs))
        self.obs_columns = tuple(cols)
        self.history = max(e.l for e in self.models)
        self._out_idx = [
            np.array([self.obs_columns.index(c) for c in e.outputs]) for e in self.models
        ]

    @property
    def state_columns(self) -> list[str]:
        """``s.<agent>.<i>`` for each kept element of each agent's mu."""
        return [
            f"s.{e.agent}.{i}"
            for e, k in zip(self.models, self.dims, strict=True)
            for i in range(k)
        ]

    def mu(
        self, u_hist: NDArray[np.float64], y_hist: NDArray[np.float64], n_hist: NDArray[np.int64]
    ) -> NDArray[np.float64]:
        """The kept mu of every agent, concatenated (B, sum of dims); NaN: window incomplete."""
        parts = []
        for e, k, idx in zip(self.models, self.dims, self._out_idx, strict=True):
            if self.use_current_frame:
                # mu(t+1) with u(t) at its mean: lags u(t), u(t-1..t-l+1), y(t..t-l+1)
                u_lags: list[NDArray[np.float64] | None] = [None] + [
                    u_hist[:, j] for j in range(e.l - 1)
                ]
                y_lags = [y_hist[:, j][:, idx] for j in range(e.l)]
                need = e.l
            else:
                # mu(t): lags u(t-1..t-l), y(t-1..t-l) (paper step 1, Eq. 5)
                u_lags = [u_hist[:, j] for j in range(e.l)]
                y_lags = [y_hist[:, j + 1][:, idx] for j in range(e.l)]
                need = e.l + 1
            if self.inputs_at_mean:
                u_lags = [None] * e.l
            ok = n_hist >= need
            for lag in [*u_lags, *y_lags]:
                if lag is not None:
                    ok &= np.isfinite(lag).all(axis=1)
            mu = np.full((y_hist.shape[0], k), np.nan)
            if ok.any():
                mu[ok] = past_states(
                    e,
                    [None if lag is None else lag[ok] for lag in u_lags],
                    [lag[ok] for lag in y_lags],
                    k,
                )  # Eq. 5
            parts.append(mu)
        return np.concatenate(parts, axis=1)

    def encode(
        self, u_hist: NDArray[np.float64], y_hist: NDArray[np.float64], n_hist: NDArray[np.int64]
    ) -> NDArray[np.int32]:
        """Quantized mu; a whole agent is ``LOST`` when its window is incomplete."""
        return quantize(self.mu(u_hist, y_hist, n_hist), self.bins)

    def to_dict(self) -> dict[str, Any]:
        """Kind, bins, the timing options and every model (enough to rebuild the state).

        Each model is its whole document (docs/contract.md, section 3) with the sha256 of its
        file and the number of states kept, so that reading it back goes
        through the one model loader.
        """
        from ..io import model_to_dict

        return {
            "kind": self.kind,
            "bins": list(self.bins),
            "use_current_frame": self.use_current_frame,
            "inputs_at_mean": self.inputs_at_mean,
            "remember_lost": self.remember_lost,
            "agents": [e.agent for e in self.models],
            "models": [
                {
                    "model": model_to_dict(e),
                    "states": k,
                    "sha256": getattr(e, "sha256", ""),
                    "file": getattr(e, "file", ""),
                }
                for e, k in zip(self.models, self.dims, strict=True)
            ],
        }


class CurrentEncoder(StateEncoder):
    """The current position: the agents' current features, standardized and quantized.

    Parameters
    ----------
    columns : sequence of str
        Observation columns, e.g. ``y.ball.xc``.
    standardizer : Standardizer
        Fitted means and standard deviations of those columns.
    bins : sequence of float
        Cell edges on the standardized values.
    remember_lost : bool
        A lost agent keeps (recoded) the cells where it was last seen.
    """

    kind = "current"

    def __init__(
        self,
        columns: Sequence[str],
        standardizer: Standardizer,
        bins: Sequence[float] = PAPER_BINS,
        remember_lost: bool = False,
    ) -> None:
        self.remember_lost = remember_lost
        self.obs_columns = tuple(columns)
        self.standardizer = standardizer
        self.bins = tuple(float(b) for b in bins)

    def encode(
        self, u_hist: NDArray[np.float64], y_hist: NDArray[np.float64], n_hist: NDArray[np.int64]
    ) -> NDArray[np.int32]:
        """Quantized standardized y(t) (NaN features are ``LOST``)."""
        return quantize(self.standardizer.transform(y_hist[:, 0]), self.bins)

    def to_dict(self) -> dict[str, Any]:
        """Kind, bins, columns and the standardization."""
        return {
            "kind": self.kind,
            "bins": list(self.bins),
            "columns": list(self.obs_columns),
            "mean": self.standardizer.mean_.tolist(),
            "std": self.standardizer.std_.tolist(),
            "remember_lost": self.remember_lost,
        }


class DiscreteEncoder(StateEncoder):
    """Integer state labels already in the ``y.*`` columns (NaN is ``LOST``)."""

    kind = "discrete"

    def __init__(self, columns: Sequence[str]) -> None:
        self.obs_columns = tuple(columns)

    def encode(
        self, u_hist: NDArray[np.float64], y_hist: NDArray[np.float64], n_hist: NDArray[np.int64]
    ) -> NDArray[np.int32]:
        """The labels of y(t) as integers; ``ValueError`` on a non-integer label."""
        y = y_hist[:, 0]
        finite = np.isfinite(y)
        if np.any(y[finite] != np.round(y[finite])):
            raise ValueError("discrete state columns must hold integer labels")
        return np.where(finite, np.nan_to_num(y), LOST).astype(CODE_DTYPE)

    def to_dict(self) -> dict[str, Any]:
        """Kind and columns."""
        return {"kind": self.kind, "columns": list(self.obs_columns)}


def encoder_from_dict(d: Mapping[str, Any]) -> StateEncoder:
    """Rebuild an encoder from :meth:`StateEncoder.to_dict` (e.g. a Q-table's metadata)."""
    kind = d.get("kind")
    if kind == "cva":
        from ..io import model_from_dict

        if "models" not in d:
            raise KeyError(
                "models (a Q-table whose state does not hold whole models: learn it again)"
            )
        models = [
            model_from_dict(
                e["model"], "<qtable>", file=str(e.get("file", "")), sha256=str(e.get("sha256", ""))
            )
            for e in d["models"]
        ]
        dims = {m.agent: int(e["states"]) for m, e in zip(models, d["models"], strict=True)}
        return CVAEncoder(
            models,
            d["bins"],
            bool(d.get("use_current_frame", False)),
            bool(d.get("inputs_at_mean", False)),
            bool(d.get("remember_lost", False)),
            dims,
        )
    if kind == "current":
        st = Standardizer()
        st.mean_ = np.asarray(d["mean"], dtype=float)
        st.std_ = np.asarray(d["std"], dtype=float)
        return CurrentEncoder(d["columns"], st, d["bins"], bool(d.get("remember_lost", False)))
    if kind == "discrete":
        return DiscreteEncoder(d["columns"])
    raise ValueError(f"unknown state kind {kind!r}")

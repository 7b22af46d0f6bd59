"""One-step predictions of a model over a log (the paper's Figs. 5, 6 and 12).

``y_hat(t) = output_mean + C mu(t) + D (u(t) - input_mean)`` with ``mu(t)``
from the past window (Eq. 5 and the y-rows of Eq. 2); the prediction error
is ``y(t) - y_hat(t)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..contract import Log
from ..errors import LogError
from .model import Model, predict
from .windows import SPREAD_LIMIT

__all__ = ["FeatureError", "prediction_table", "summarize_errors"]


@dataclass(frozen=True)
class FeatureError:
    """Prediction error figures of one output feature over the predicted steps."""

    feature: str
    predicted: int
    rms: float
    variance: float

    @property
    def ratio(self) -> float:
        """Error variance over the feature's own variance (1 = no better than its mean)."""
        return self.rms**2 / self.variance if self.variance > 0 else float("nan")


def prediction_table(model: Model, log: Log) -> pd.DataFrame:
    """Predict every step of ``log`` one step ahead with ``model``.

    Returns
    -------
    pandas.DataFrame
        ``episode`` (and ``timestamp`` if the log has one), then for each
        output ``y.A.f`` the columns ``y.A.f``, ``pred.A.f`` and ``err.A.f``
        (NaN where the past window is incomplete or the feature unobserved).

    Raises
    ------
    LogError
        The log lacks a column the model needs.
    """
    table = log.table
    missing = [c for c in (*model.inputs, *model.outputs) if c not in table.columns]
    if missing:
        raise LogError(log.source, f"missing column {missing[0]!r} needed by model {model.agent!r}")
    u = table[list(model.inputs)].to_numpy(np.float64)
    y = table[list(model.outputs)].to_numpy(np.float64)
    for names, values in ((model.inputs, u), (model.outputs, y)):
        _check_magnitude(log.source, names, values)
    episode = table["episode"].to_numpy(np.int64)
    y_hat = predict(model, u, y, episode)
    if not np.isfinite(y[model.l :] - y_hat[model.l :]).any():
        raise LogError(
            log.source,
            f"no step to predict with model {model.agent!r}: no "
            f"{model.l + 1} consecutive rows with {', '.join(model.inputs)} and "
            f"{', '.join(model.outputs)} all finite in one episode",
        )
    out = {"episode": episode}
    if "timestamp" in table.columns:
        out["timestamp"] = table["timestamp"].to_numpy(np.int64)
    for j, col in enumerate(model.outputs):
        tail = col[2:]  # "A.f" of "y.A.f"
        out[col] = y[:, j]
        out[f"pred.{tail}"] = y_hat[:, j]
        out[f"err.{tail}"] = y[:, j] - y_hat[:, j]
    return pd.DataFrame(out)


def _check_magnitude(source: str, names: tuple[str, ...], values: np.ndarray) -> None:
    """Values whose squares overflow float64 give inf errors: refuse them, naming the column."""
    with np.errstate(invalid="ignore"):
        big = np.abs(values) > SPREAD_LIMIT
    if big.any():
        row, col = (int(i[0]) for i in np.nonzero(big))
        raise LogError(
            source,
            f"column {names[col]!r} holds {values[row, col]:.3g} (row {row}): "
            f"too large for float64 errors (|values| up to {SPREAD_LIMIT:.0e} are "
            "supported): rescale it, e.g. change its units",
        )


def summarize_errors(model: Model, table: pd.DataFrame) -> list[FeatureError]:
    """RMS one-step error per feature over the steps where it is defined."""
    result = []
    for col in model.outputs:
        err = table[f"err.{col[2:]}"].to_numpy(np.float64)
        obs = table[col].to_numpy(np.float64)
        ok = np.isfinite(err)
        rms = float(np.sqrt(np.mean(err[ok] ** 2))) if ok.any() else float("nan")
        var = float(np.var(obs[ok])) if ok.sum() > 1 else float("nan")
        result.append(FeatureError(col, int(ok.sum()), rms, var))
    return result

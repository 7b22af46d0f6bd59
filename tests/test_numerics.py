"""Numerical robustness: extreme scales, never-finite channels, a singular horizon (issue 17).

CVA is scale-free in exact arithmetic: the canonical correlations do not
change when a channel is multiplied by a constant (they are the cosines of
the angles between the past and future spaces).  Inside the supported range
of spreads that must hold in float64 too; outside it the answer is a clear
error naming the channel, never a warning, a LinAlgError or a false
"constant".
"""

from __future__ import annotations

from typing import Literal

import numpy as np
import pytest
from typer.testing import CliRunner

from cvatool import io
from cvatool.cli import app
from cvatool.contract import Log
from cvatool.errors import IdentificationError
from cvatool.ident import SearchOptions, identify
from cvatool.ident.windows import SPREAD_LIMIT

runner = CliRunner()
OPTS = SearchOptions(procedure="aic", l_max=3)


def _system(steps: int = 3000, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """One input, two outputs: y0 follows u, y1 follows y0 (an offset of 50)."""
    rng = np.random.default_rng(seed)
    u = rng.normal(size=(steps, 1))
    y = np.zeros((steps, 2))
    for t in range(2, steps):
        y[t, 0] = 0.7 * y[t - 1, 0] + u[t - 1, 0] + 0.1 * rng.normal()
        y[t, 1] = 0.5 * y[t - 1, 1] + 0.3 * y[t - 1, 0] + 0.1 * rng.normal()
    return u, y + np.array([0.0, 50.0])


@pytest.mark.parametrize("exponent", [-120, -60, -8, 8, 60, 120])
def test_canonical_correlations_do_not_change_when_a_channel_is_rescaled(exponent: int) -> None:
    u, y = _system()
    base = identify(u, y, options=OPTS)
    scaled = y.copy()
    scaled[:, 0] *= 10.0**exponent
    with np.errstate(all="raise"):  # no overflow, underflow to subnormals or invalid value
        other = identify(u, scaled, options=OPTS)
    assert (other.l, other.n) == (base.l, base.n) == (3, 2)
    np.testing.assert_allclose(
        other.canonical_correlations, base.canonical_correlations, rtol=1e-9, atol=1e-12
    )
    # the model follows the units: C's row of the rescaled output scales with it
    np.testing.assert_allclose(np.abs(other.C[0]), np.abs(base.C[0]) * 10.0**exponent, rtol=1e-6)


@pytest.mark.parametrize(
    ("factor", "problem"),
    [
        (1e300, r"feature y\.agent\.0 spans .* too large for float64 moments"),
        (1e150, r"feature y\.agent\.0 spans .* too large for float64 moments"),
        (1e-150, r"feature y\.agent\.0 varies by only .* too little for float64 moments"),
        (1e-300, r"feature y\.agent\.0 varies by only .* too little for float64 moments"),
    ],
)
def test_spreads_outside_float64_moments_are_clear_errors(factor: float, problem: str) -> None:
    u, y = _system(1000)
    y[:, 0] *= factor
    # numpy ignores underflow by default (never a warning); the rest would print one
    with (
        np.errstate(over="raise", divide="raise", invalid="raise"),
        pytest.raises(IdentificationError, match=problem),
    ):
        identify(u, y, options=OPTS)


def test_the_limits_are_where_squares_stay_normal_float64() -> None:
    # squares of the spread and their sums over 1e12 windows stay finite and normal
    tiny = np.finfo(np.float64).tiny
    assert (1 / SPREAD_LIMIT) ** 2 > tiny * 1e16
    assert SPREAD_LIMIT**2 * 1e12 < np.finfo(np.float64).max / 1e4


def test_a_truly_constant_feature_is_still_called_constant() -> None:
    u, y = _system(1000)
    y[:, 0] = 1e-300  # constant, however small
    with pytest.raises(IdentificationError, match=r"feature y\.agent\.0 is constant"):
        identify(u, y, options=OPTS)


def _log_of(u: np.ndarray, y: np.ndarray) -> Log:
    import pandas as pd

    table = {"episode": np.zeros(len(u), np.int64), "u.v": u[:, 0], "u.phi": np.zeros(len(u))}
    table["u.phi"][::3] = 1.0
    for j in range(y.shape[1]):
        table[f"y.ball.f{j}"] = y[:, j]
    return Log(table=pd.DataFrame(table))


@pytest.mark.parametrize("factor", [1e300, 1e-300])
def test_identify_classify_and_predict_on_extreme_logs_say_one_line(tmp_path, factor) -> None:
    u, y = _system(800)
    good = tmp_path / "good.parquet"
    io.write_log(_log_of(u, y), good)
    bad = tmp_path / "bad.parquet"
    io.write_log(_log_of(u, y * factor), bad)
    for args in (["identify", str(bad)], ["classify", str(bad)]):
        res = runner.invoke(app, args)
        assert res.exit_code == 1, res.output
        assert res.stderr.count("\n") == 1 and res.stderr.startswith(
            f"cvatool: error: {bad}: agent 'ball': feature y.ball.f0 "
        ), res.stderr
        assert "Warning" not in res.stderr
    assert runner.invoke(app, ["identify", str(good), "-o", str(tmp_path / "m")]).exit_code == 0
    res = runner.invoke(app, ["predict", str(tmp_path / "m" / "ball.json"), str(bad)])
    if factor > 1:
        assert res.exit_code == 1
        assert res.stderr.startswith(f"cvatool: error: {bad}: column 'y.ball.f")
        assert "too large" in res.stderr and res.stderr.count("\n") == 1
    else:  # tiny values are no problem for predictions: the errors are simply large
        assert res.exit_code == 0, res.stderr
        assert res.stderr == ""


def test_an_input_that_is_never_finite_is_named() -> None:
    u, y = _system(500)
    u[:] = np.nan
    with pytest.raises(IdentificationError, match=r"input u\.0 is never finite"):
        identify(u, y, options=OPTS)
    u, y = _system(500)
    y[:, 1] = np.nan
    with pytest.raises(IdentificationError, match=r"feature y\.agent\.1 is never finite"):
        identify(u, y, options=OPTS)


def _coloured(steps: int = 512, seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """A single input made of two sinusoids: exciting up to order 4 only.

    With the future inputs projected out, the past at l >= 3 (u(t-1..t-l)
    beside u(t..t+l-1): 2l >= 6 lags of an order-4 signal) is singular.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(steps)
    u = np.sin(0.3 * t) + 0.5 * np.sin(1.1 * t)
    y = np.zeros(steps)
    for i in range(2, steps):
        y[i] = 1.2 * y[i - 1] - 0.5 * y[i - 2] + u[i - 1] + 0.05 * rng.normal()
    return u[:, None], y[:, None]


@pytest.mark.parametrize("procedure", ["aic", "paper"])
def test_a_singular_horizon_ends_the_search_with_the_reason(
    procedure: Literal["aic", "paper"],
) -> None:
    u, y = _coloured()
    opts = SearchOptions(procedure=procedure, l_max=6, threshold=-100.0)
    model = identify(u, y, options=opts)
    assert model.l <= 2  # the best of the horizons that worked
    left_out = [r for r in model.search if r.note is not None]
    assert len(left_out) == 1
    row = left_out[0]
    assert row.l == 3 and np.isnan(row.log_det_R) and np.isnan(row.aic)
    assert row.note is not None
    assert "is singular" in row.note and "the search ends at l=2" in row.note
    assert model.warnings == (row.note,)
    assert all(r.l <= 2 for r in model.search if r.note is None)
    # the same l and n as a search limited to l_max=2 from the start
    short = identify(u, y, options=SearchOptions(procedure=procedure, l_max=2, threshold=-100.0))
    assert (model.l, model.n) == (short.l, short.n)
    np.testing.assert_allclose(model.A, short.A)


def test_a_singular_horizon_is_in_the_model_file_and_a_warning(tmp_path) -> None:
    import json

    import pandas as pd

    u, y = _coloured()
    log = Log(table=pd.DataFrame({"u.v": u[:, 0], "y.arm.x": y[:, 0]}))
    path = tmp_path / "arm.parquet"
    io.write_log(log, path)
    res = runner.invoke(
        app, ["identify", str(path), "--procedure", "aic", "-o", str(tmp_path / "m")]
    )
    assert res.exit_code == 0, res.stderr
    assert res.stderr.startswith(f"cvatool: warning: {path}: agent 'arm': l >= 3 left out: ")
    assert res.stderr.count("\n") == 1
    doc = json.loads((tmp_path / "m" / "arm.json").read_text())
    notes = [r for r in doc["search"] if "note" in r]
    assert len(notes) == 1 and notes[0]["log_det_R"] is None and notes[0]["l"] == 3
    assert io.read_model(tmp_path / "m" / "arm.json").warnings == (notes[0]["note"],)


def test_with_no_horizon_left_the_error_is_the_singular_covariance() -> None:
    u, y = _coloured()
    # one sinusoid (order 2) and l fixed at 2: u(t-2..t+1) are 4 lags of it, so the
    # projected past is singular at the only horizon searched
    u = np.sin(0.3 * np.arange(len(u)))[:, None]
    opts = SearchOptions(procedure="aic", l_max=4, l=2)
    with pytest.raises(IdentificationError, match="is singular"):
        identify(u, y, options=opts)

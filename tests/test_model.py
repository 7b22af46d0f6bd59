"""Model JSON (CONTRACT 3), schema, and states/predictions against the plain reference."""

from __future__ import annotations

import dataclasses
import json

import jsonschema
import numpy as np
import pandas as pd
import pytest
import reference_cva as ref

from cvatool import ident, io
from cvatool.contract import Log
from cvatool.errors import IdentificationError, ModelError
from cvatool.ident import identify_log, model

SCHEMA = io.load_schema("model")
INPUTS = ["u.v", "u.phi"]
OUTPUTS = ["y.ball.xc", "y.ball.yc"]


@pytest.fixture(scope="module")
def fitted():
    rng = np.random.default_rng(21)
    sim = ref.simulate(rng, 2, 2, 2, 1200, noise=0.5, offset=50.0)
    u, y = sim["u"], sim["y"].copy()
    y[300:302, 1] = np.nan
    ep = np.repeat([0, 1], 600)
    fit = ident.identify(
        u,
        y,
        ep,
        ident.SearchOptions(procedure="aic", l_max=3),
        agent="ball",
        inputs=INPUTS,
        outputs=OUTPUTS,
    )
    mod = model.Model.of(fit, "mem.parquet")
    return u, y, ep, fit, mod


def test_json_round_trip_and_schema(fitted, tmp_path):
    *_, mod = fitted
    doc = io.model_to_dict(mod)
    text = json.dumps(doc, allow_nan=False)  # plain JSON types only
    jsonschema.validate(json.loads(text), SCHEMA)
    assert doc["p"] == 2 and doc["m"] == 2 and doc["n_over_p"] == mod.n / 2
    assert sum(r["selected"] for r in doc["search"]) == 1
    path = tmp_path / "ball.json"
    path.write_text(text)
    back = io.read_model(path)
    assert back.file == str(path) and len(back.sha256) == 64 and back.source == "mem.parquet"
    for name in (
        "A",
        "B",
        "C",
        "D",
        "noise_covariance",
        "estimator",
        "past_mean",
        "input_mean",
        "output_mean",
        "output_variance",
        "canonical_correlations",
    ):
        np.testing.assert_array_equal(getattr(back, name), getattr(mod, name))
    assert io.model_to_dict(back) == doc
    assert back.search == mod.search and back.options == mod.options


def test_nan_becomes_null(fitted):
    *_, mod = fitted
    doc = io.model_to_dict(dataclasses.replace(mod, aic=float("nan")))
    assert doc["aic"] is None
    jsonschema.validate(doc, SCHEMA)


@pytest.mark.parametrize(
    ("change", "problem"),
    [
        ({"contract": "2"}, "contract version '2' is not supported (expected '1')"),
        ({"theta": None}, "missing key 'theta'"),
    ],
)
def test_from_dict_errors(fitted, change, problem):
    *_, mod = fitted
    doc = io.model_to_dict(mod)
    doc.update(change)
    if change.get("theta", 0) is None:
        del doc["theta"]
    with pytest.raises(ModelError) as info:
        io.model_from_dict(doc, "m.json")
    assert info.value.problem == problem
    assert str(info.value) == f"m.json: {problem}"


def test_states_and_predictions_match_reference(fitted):
    u, y, ep, fit, mod = fitted
    ts = ref.valid_windows(ep, u, y, mod.l, mod.k)
    plain = ref.fit(u, y, ts, mod.l, mod.k, ns=[mod.n])
    mu = model.estimate_states(mod, u, y, ep)
    got = mu[ts]
    want = plain.mu[mod.n]
    signs = np.sign(np.sum(got * want, axis=0))  # canonical directions are defined up to sign
    np.testing.assert_allclose(got * signs, want, rtol=1e-7, atol=1e-8)
    resid = y[ts] - model.predict(mod, u, y, ep)[ts]
    np.testing.assert_allclose(resid, plain.eps[mod.n], rtol=1e-7, atol=1e-8)
    np.testing.assert_allclose(resid.T @ resid / len(ts), mod.noise_covariance, rtol=1e-8)
    assert np.linalg.slogdet(mod.noise_covariance)[1] == pytest.approx(mod.log_det_R, abs=1e-10)
    assert mod.log_det_R == pytest.approx(plain.log_det_R[mod.n], abs=1e-9)
    assert np.isnan(mu[: mod.l]).all() and np.isnan(mu[600 : 600 + mod.l]).all()
    assert np.isnan(mu[301 : 302 + mod.l]).all() and np.isfinite(mu[302 + mod.l]).all()


def test_identify_log_one_pass_over_agents():
    rng = np.random.default_rng(5)
    sim = ref.simulate(rng, 2, 2, 2, 800, noise=0.5)
    sim2 = ref.simulate(rng, 1, 2, 1, 800, noise=0.5)
    frame = pd.DataFrame(
        {
            "episode": np.repeat([0, 1], 400),
            "u.v": sim["u"][:, 0],
            "u.phi": sim["u"][:, 1],
            "y.ball.xc": sim["y"][:, 0],
            "y.ball.yc": sim["y"][:, 1],
            "y.goal.xl": 3.0,
            "y.line.xl": sim2["y"][:, 0],
        }
    )
    out = identify_log(
        Log(frame), options=ident.SearchOptions(procedure="aic", l_max=2), chunk_rows=97
    )
    assert list(out) == ["ball", "goal", "line"]
    assert isinstance(out["goal"], IdentificationError)
    assert "y.goal.xl is constant" in str(out["goal"])
    single = ident.identify(
        frame[["u.v", "u.phi"]],
        frame[OUTPUTS],
        frame["episode"],
        ident.SearchOptions(procedure="aic", l_max=2),
    )
    ball = out["ball"]
    assert isinstance(ball, ident.Identification)
    assert (ball.l, ball.n) == (single.l, single.n)
    assert ball.log_det_R == pytest.approx(single.log_det_R, rel=1e-10)

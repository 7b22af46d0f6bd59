"""The nearest-prototype rule, ties, custom prototypes, predictability and model checks.

Every expected value is worked by hand from the default prototypes
(goal and line (0.5, 1), stationary opponent (0.75, 1), ball (2, 2),
moving opponent (1.5, 3)) and the documented metric and tie rule.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cvatool.classify import (
    DEFAULT_PROTOTYPES,
    Prototype,
    PrototypeError,
    classify_model,
    classify_point,
    classify_points,
    load_prototypes,
    predictability_db,
)
from cvatool.errors import ModelError


def make_model(
    agent: str = "ball",
    *,
    n: int = 4,
    p: int = 2,
    l: int = 2,
    r_diag: list[float] | None = None,
    variance: list[float] | None = None,
) -> dict[str, Any]:
    """A hand-made model dict with CONTRACT 3's keys (theta etc. are not read by classify)."""
    r_diag = r_diag if r_diag is not None else [1.0] * p
    m = 2
    model: dict[str, Any] = {
        "contract": "1",
        "agent": agent,
        "inputs": ["u.v", "u.phi"],
        "outputs": [f"y.{agent}.f{i}" for i in range(p)],
        "m": m,
        "p": p,
        "l": l,
        "k": l,
        "n": n,
        "n_over_p": n / p,
        "n_samples": 400,
        "theta": {
            "A": np.zeros((n, n)).tolist(),
            "B": np.zeros((n, m)).tolist(),
            "C": np.zeros((p, n)).tolist(),
            "D": np.zeros((p, m)).tolist(),
        },
        "noise_covariance": np.diag(r_diag).tolist(),
        "estimator": {
            "matrix": np.zeros((n, l * (m + p))).tolist(),
            "past_mean": [0.0] * (l * (m + p)),
        },
        "canonical_correlations": [0.5] * n,
        "search": [{"l": l, "k": l, "n": n, "log_det_R": 0.0, "aic": 0.0, "selected": True}],
    }
    if variance is not None:
        model["output_variance"] = variance
    return model


# --- the rule on hand-made points ------------------------------------------------------------


@pytest.mark.parametrize(
    ("x", "y", "name", "cls", "dist"),
    [
        (0.5, 1.0, "goal and line", "stationary", 0.0),
        (0.75, 1.0, "stationary opponent", "stationary", 0.0),
        (2.0, 2.0, "ball", "passive", 0.0),
        (1.5, 3.0, "moving opponent", "active", 0.0),
        # goal as docs/notes.md, note 2, gives it: n = 2, p = 6 -> (1/3, 1); 0.5 - 1/3 = 1/6
        (2 / 6, 1.0, "goal and line", "stationary", 1 / 6),
        # (1, 3): ball sqrt(1 + 1) = 1.414, moving opponent 0.5
        (1.0, 3.0, "moving opponent", "active", 0.5),
        # (2, 1): ball 1, stationary opponent 1.25
        (2.0, 1.0, "ball", "passive", 1.0),
        # (1.5, 6): far above everything; moving opponent 3
        (1.5, 6.0, "moving opponent", "active", 3.0),
    ],
)
def test_nearest_prototype_on_hand_made_points(
    x: float, y: float, name: str, cls: str, dist: float
) -> None:
    proto, d = classify_point(x, y)
    assert (proto.name, proto.agent_class) == (name, cls)
    assert d == pytest.approx(dist, abs=1e-12)


def test_tie_between_classes_goes_to_the_simpler_class() -> None:
    # (1.75, 2.5) is exactly halfway between ball (2, 2) and moving opponent (1.5, 3):
    # both at sqrt(0.0625 + 0.25).
    proto, d = classify_point(1.75, 2.5)
    assert proto.agent_class == "passive"
    assert d == pytest.approx(math.sqrt(0.3125))
    # The list order does not matter between classes.
    proto_rev, _ = classify_point(1.75, 2.5, tuple(reversed(DEFAULT_PROTOTYPES)))
    assert proto_rev.agent_class == "passive"


def test_tie_within_a_class_goes_to_the_first_listed() -> None:
    # (0.625, 1) is halfway between goal and line (0.5, 1) and stationary opponent (0.75, 1).
    proto, d = classify_point(0.625, 1.0)
    assert proto.name == "goal and line"
    assert d == pytest.approx(0.125)
    proto_rev, _ = classify_point(0.625, 1.0, tuple(reversed(DEFAULT_PROTOTYPES)))
    assert proto_rev.name == "stationary opponent"


def test_near_tie_within_tolerance_counts_as_tie_but_a_real_gap_does_not() -> None:
    protos = (Prototype("a", "active", 0.0, 0.0), Prototype("s", "stationary", 2.0, 0.0))
    assert classify_point(1.0 + 1e-13, 0.0, protos)[0].name == "s"  # within tolerance: tie
    assert classify_point(0.999, 0.0, protos)[0].name == "a"  # clearly nearer to a


def test_scale_changes_the_metric() -> None:
    # (1.9, 3): plain Euclidean: ball sqrt(0.01 + 1) = 1.005, moving opponent 0.4 -> active.
    assert classify_point(1.9, 3.0)[0].agent_class == "active"
    # With l divided by 10: ball sqrt(0.01 + 0.01) = 0.1414, moving opponent 0.4 -> passive.
    proto, d = classify_point(1.9, 3.0, scale=(1.0, 10.0))
    assert proto.agent_class == "passive"
    assert d == pytest.approx(math.sqrt(0.02))
    with pytest.raises(ValueError, match="positive"):
        classify_point(1.0, 1.0, scale=(0.0, 1.0))


def test_custom_prototypes() -> None:
    protos = (
        Prototype("slow", "stationary", 1.0, 1.0),
        Prototype("fast", "active", 1.0, 5.0),
    )
    # l = 2 is nearer slow (1) than fast (3); l = 4 the other way.
    idx, dist = classify_points([[1.0, 2.0], [1.0, 4.0], [1.0, 3.0]], protos)
    assert idx.tolist() == [0, 1, 0]  # l = 3 is a tie: stationary wins
    assert dist.tolist() == pytest.approx([1.0, 1.0, 2.0])


def test_prototype_validates_its_class_and_coordinates() -> None:
    with pytest.raises(ValueError, match="not one of stationary, passive, active"):
        Prototype("x", "chaotic", 1.0, 1.0)
    with pytest.raises(ValueError, match="finite"):
        Prototype("x", "active", float("nan"), 1.0)
    with pytest.raises(ValueError, match="at least one"):
        classify_points([[1.0, 1.0]], ())


# --- rows of one model ------------------------------------------------------------------------


def test_predictability_in_db() -> None:
    # 10 log10(100 / 1) = 20 dB, 10 log10(4 / 4) = 0 dB
    assert predictability_db([100.0, 4.0], np.diag([1.0, 4.0])).tolist() == [20.0, 0.0]


def test_classify_model_row() -> None:
    row = classify_model(
        make_model("ball", n=4, p=2, l=2, r_diag=[4.0, 0.25], variance=[400.0, 25.0])
    )
    assert row["agent"] == "ball"
    assert (row["l"], row["n"], row["p"], row["n_over_p"]) == (2, 4, 2, 2.0)
    assert row["class"] == "passive"
    assert row["prototype"] == "ball"
    assert row["distance"] == 0.0
    assert row["mover"] is None
    # log|R| = log 4 + log 0.25 = 0
    assert row["log_det_R"] == pytest.approx(0.0, abs=1e-12)
    # 10 log10(400 / 4) = 20, 10 log10(25 / 0.25) = 20
    assert row["predictability"] == pytest.approx(20.0)
    assert row["prediction_error.y.ball.f0"] == pytest.approx(2.0)
    assert row["prediction_error.y.ball.f1"] == pytest.approx(0.5)


def test_stored_log_det_r_is_used_when_present() -> None:
    model = make_model(r_diag=[1.0, 1.0])
    model["log_det_R"] = -1.5
    assert classify_model(model)["log_det_R"] == -1.5


def test_mover_by_predictability_threshold() -> None:
    # Opponent n = 6, p = 4, l = 3: n/p = 1.5 -> active.
    # R = 1 on variance 1e4: 40 dB; R = 100 on variance 1e3: 10 dB.
    sharp = make_model("agent", n=6, p=4, l=3, r_diag=[1.0] * 4, variance=[1e4] * 4)
    blurred = make_model("agent", n=6, p=4, l=3, r_diag=[100.0] * 4, variance=[1e3] * 4)
    assert classify_model(sharp)["mover"] == "predictable"
    assert classify_model(blurred)["mover"] == "unpredictable"
    assert classify_model(sharp, mover_threshold_db=45.0)["mover"] == "unpredictable"
    assert classify_model(blurred, mover_threshold_db=10.0)["mover"] == "predictable"
    # Without output_variance, predictability and mover are unknown.
    row = classify_model(make_model("agent", n=6, p=4, l=3))
    assert row["class"] == "active"
    assert (row["predictability"], row["mover"]) == (None, None)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"contract": "2"}, "contract version '2'"),
        ({"n": None}, None),
        ({"noise_covariance": [[1.0]]}, "'noise_covariance' has the wrong shape"),
    ],
)
def test_invalid_model_dicts_raise_model_error(change: dict[str, Any], message: str | None) -> None:
    # Model dicts are checked by the one model loader, cvatool.io.model_from_dict.
    model = make_model()
    model.update(change)
    if change.get("n", 1) is None:
        del model["n"]
        message = "missing key 'n'"
    with pytest.raises(ModelError) as info:
        classify_model(model, source="m.json")
    assert str(info.value).startswith("m.json: ")
    assert message is not None and message in str(info.value)


def test_classify_accepts_a_model_object() -> None:
    from cvatool import io

    d = make_model("ball", n=4, p=2, l=2, r_diag=[4.0, 1.0], variance=[400.0, 100.0])
    assert classify_model(io.model_from_dict(d)) == classify_model(d)


# --- prototype files --------------------------------------------------------------------------


def test_load_prototypes_csv_and_json(tmp_path: Path) -> None:
    csv_file = tmp_path / "p.csv"
    csv_file.write_text("name,class,n_over_p,l\ngoal,stationary,0.33,1\nball,passive,2,2\n")
    expected = (Prototype("goal", "stationary", 0.33, 1.0), Prototype("ball", "passive", 2.0, 2.0))
    assert load_prototypes(csv_file) == expected
    json_file = tmp_path / "p.json"
    json_file.write_text(
        json.dumps(
            {
                "prototypes": [
                    {"name": "goal", "class": "stationary", "n_over_p": 0.33, "l": 1},
                    {"name": "ball", "class": "passive", "n_over_p": 2, "l": 2},
                ]
            }
        )
    )
    assert load_prototypes(json_file) == expected
    # name is optional: defaults to the class
    bare = tmp_path / "bare.csv"
    bare.write_text("class,n_over_p,l\nactive,1.5,3\n")
    assert load_prototypes(bare) == (Prototype("active", "active", 1.5, 3.0),)


@pytest.mark.parametrize(
    ("name", "text", "message"),
    [
        ("p.csv", "class,n_over_p,l\nchaotic,1,1\n", "prototype 1: prototype 'chaotic': class"),
        ("p.csv", "class,n_over_p\nactive,1\n", "CSV header lacks l"),
        ("p.csv", "class,n_over_p,l\nactive,x,1\n", "prototype 1: n_over_p and l must be numbers"),
        ("p.csv", "class,n_over_p,l\n", "no prototypes"),
        ("p.json", "{not json", "not JSON"),
        ("p.json", '[{"class": "active", "l": 1}]', "prototype 1: missing n_over_p"),
        ("p.txt", "", "must be .csv or .json"),
    ],
)
def test_bad_prototype_files(tmp_path: Path, name: str, text: str, message: str) -> None:
    f = tmp_path / name
    f.write_text(text)
    with pytest.raises(PrototypeError, match="^" + str(f).replace("\\", "\\\\")) as info:
        load_prototypes(f)
    assert message is not None and message in str(info.value)
    with pytest.raises(PrototypeError, match="no such file"):
        load_prototypes(tmp_path / "missing.csv")

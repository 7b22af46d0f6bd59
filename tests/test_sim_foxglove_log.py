"""The vectorised encoder writes the dict builders' messages: the same JSON, numbers rounded."""

from __future__ import annotations

import base64
import json
from typing import Any

import numpy as np
import pandas as pd
import pytest

from cvatool.errors import OptionError
from cvatool.sim import foxglove as fx
from cvatool.sim.foxglove_log import DIGITS, TRUTH, LogEncoder
from cvatool.sim.render import Renderer, Snapshot
from cvatool.sim.run import run
from cvatool.sim.settings import Settings

S = Settings()


def sim_table(opponent: str = "random", episodes: int = 3, steps: int = 60) -> pd.DataFrame:
    """A sim log with truth columns (random poses: the encoder must not care)."""
    t = run("explore", opponent, episodes=episodes, steps=steps, seed=1).table.copy()
    rng = np.random.default_rng(0)
    for obj, names in TRUTH.items():
        if obj == "agent" and opponent == "none":
            continue
        for k in names:
            t[f"truth.{obj}.{k}"] = rng.uniform(-1.5, 1.5, len(t))
    feats = [c for c in t.columns if c.startswith("y.")]
    fake = rng.uniform(0, 250, (len(t), len(feats)))  # more NaN patterns than the sim makes
    fake[rng.random(fake.shape) < 0.3] = np.nan
    t.loc[t.index[::2], feats] = fake[::2]
    return t


def reference(row: pd.Series, features: list[str], agent: bool) -> dict[str, dict[str, Any]]:
    snap = Snapshot(
        (row["truth.learner.x"], row["truth.learner.y"], row["truth.learner.theta"]),
        (row["truth.ball.x"], row["truth.ball.y"]),
        (row["truth.agent.x"], row["truth.agent.y"], row["truth.agent.theta"]) if agent else None,
    )
    return fx.step_messages(snap, {c: row[c] for c in features}, int(row["timestamp"]), S)


QUANTUM = {"translation": 10.0 ** -DIGITS["metre"], "rotation": 10.0 ** -DIGITS["quaternion"]}
"""A number's rounding by where it sits: poses in /tf, else image coordinates (pixels)."""


def same_json(text: bytes, message: Any) -> bool:
    """``text`` parses to ``message`` as ``json.dumps`` writes it: the same keys, lists,
    strings and integers (stamps, sizes stay integers); every float within half the
    display quantum of its kind (:data:`cvatool.sim.foxglove_log.DIGITS`)."""
    got, want = json.loads(text), json.loads(json.dumps(message))

    def same(a: Any, b: Any, q: float) -> bool:
        if isinstance(b, dict):
            return (
                isinstance(a, dict)
                and a.keys() == b.keys()
                and all(same(a[k], b[k], QUANTUM.get(k, q)) for k in b)
            )
        if isinstance(b, list):
            return (
                isinstance(a, list)
                and len(a) == len(b)
                and all(same(x, y, q) for x, y in zip(a, b, strict=True))
            )
        if isinstance(b, float):
            ok = isinstance(a, int | float) and not isinstance(a, bool)
            return ok and abs(a - b) <= 0.5 * q * (1 + 1e-9)
        return type(a) is type(b) and a == b

    return same(got, want, 10.0 ** -DIGITS["pixel"])


def test_same_json_can_fail():
    assert same_json(b'{"a": [1, 0.5]}', {"a": (1.0, 0.5)})
    assert same_json(b'{"a": 12345e-4}', {"a": 1.23454})  # within half a pixel quantum
    assert not same_json(b'{"a": 12345e-4}', {"a": 1.23456})
    assert not same_json(b'{"rotation": {"w": 1}}', {"rotation": {"w": 0.999999999}})
    assert not same_json(b'{"sec": 1.0}', {"sec": 1})
    assert not same_json(b'{"a": 1, "b": 2}', {"a": 1})
    assert not same_json(b'{"t": "ball"}', {"t": "goal"})


@pytest.mark.parametrize("opponent", ["random", "none"])
def test_every_message_equals_the_dict_builders(opponent):
    t = sim_table(opponent)
    enc = LogEncoder(list(t.columns), S)
    # the poses are the /tf frames; /truth/<object> is the contract's (the MCAP writer's)
    assert set(enc.topics) == {
        "/camera/calibration",
        "/camera/annotations",
        "/scene",
        "/tf",
        "/tf_static",
    }
    cols = {c: t[c].to_numpy() for c in t.columns}
    out: dict[str, list[Any]] = {}
    for start in range(0, len(t), 70):  # blocks that cut episodes
        for topic, block in enc.encode(cols, start, min(start + 70, len(t))).items():
            out.setdefault(topic, []).extend(
                zip((block.rows + start).tolist(), block.messages.to_pylist(), strict=True)
            )
    patterns = set()
    for i, row in t.iterrows():
        ref = reference(row, enc.features, opponent != "none")
        for topic, message in ref.items():
            rows = dict(out[topic])
            assert same_json(rows[i], message), (topic, i)
        patterns.add(tuple(np.isfinite(row[enc.features].to_numpy(float))))
    assert len(patterns) > 3  # the features' NaN patterns are exercised
    firsts = t.index[t["episode"].diff().fillna(1) != 0].tolist()
    for topic, build in (
        ("/scene", lambda tn: fx.scene(S, tn, agent=opponent != "none")),
        ("/camera/calibration", lambda tn: fx.calibration(S, tn)),
        ("/tf_static", lambda tn: fx.camera_mount(S, tn)),
    ):
        assert [i for i, _ in out[topic]] == firsts
        for i, msg in out[topic]:
            assert same_json(msg, build(int(t["timestamp"][i])))


def test_without_truth_only_calibration_and_annotations():
    t = run("explore", "stationary", episodes=1, steps=20, seed=0, truth=False).table
    enc = LogEncoder(list(t.columns), S)
    assert set(enc.topics) == {"/camera/calibration", "/camera/annotations"}
    blocks = enc.encode({c: t[c].to_numpy() for c in t.columns})
    assert len(blocks["/camera/annotations"].messages) == 20
    with pytest.raises(ValueError, match="truth"):
        LogEncoder(list(t.columns), S, render=["camera"])
    with pytest.raises(OptionError, match="'film' is not one of camera, top"):
        LogEncoder(list(t.columns), S, render=["film"])


def test_rendered_images_and_skipped_rows():
    t = sim_table(episodes=1, steps=6)
    t.loc[2, "truth.ball.x"] = np.nan  # no truth, no pose, no picture at that step
    enc = LogEncoder(list(t.columns), S, render=["top", "camera", "camera"])
    assert enc.render == ("camera", "top")
    blocks = enc.encode({c: t[c].to_numpy() for c in t.columns})
    assert blocks["/camera/image"].rows.tolist() == [0, 1, 3, 4, 5]
    assert blocks["/tf"].rows.tolist() == [0, 1, 3, 4, 5]
    import io

    import matplotlib.image as mpimg

    msg = json.loads(blocks["/camera/image"].messages[3].as_py())
    assert msg["format"] == "png" and msg["timestamp"] == fx.stamp(int(t["timestamp"][4]))
    got = mpimg.imread(io.BytesIO(base64.b64decode(msg["data"])), format="png")
    row = t.iloc[4]
    snap = Snapshot(
        (row["truth.learner.x"], row["truth.learner.y"], row["truth.learner.theta"]),
        (row["truth.ball.x"], row["truth.ball.y"]),
        (row["truth.agent.x"], row["truth.agent.y"], row["truth.agent.theta"]),
    )
    assert np.array_equal(np.rint(got[..., :3] * 255).astype(np.uint8), Renderer(S).camera(snap))
    # the top view: the ball's trail is its seen positions of this episode, oldest first
    assert blocks["/top/image"].rows.tolist() == [0, 1, 3, 4, 5]
    msg = json.loads(blocks["/top/image"].messages[3].as_py())
    assert msg["frame_id"] == fx.TOP_VIEW and msg["timestamp"] == fx.stamp(int(t["timestamp"][4]))
    got = mpimg.imread(io.BytesIO(base64.b64decode(msg["data"])), format="png")
    trail = [(t["truth.ball.x"][i], t["truth.ball.y"][i]) for i in (0, 1, 3, 4)]
    assert np.array_equal(
        np.rint(got[..., :3] * 255).astype(np.uint8), Renderer(S).top(snap, trail)
    )
    t.loc[0, "timestamp"] = -1
    with pytest.raises(ValueError, match="negative"):
        enc.encode({c: t[c].to_numpy() for c in t.columns})


def test_top_view_trail_stays_in_its_episode_and_window():
    """Across blocks, the trail is the last TRAIL_SECONDS of the row's own episode."""
    import io

    import matplotlib.image as mpimg

    from cvatool.sim.render import TRAIL_SECONDS

    t = sim_table(episodes=2, steps=40)
    enc = LogEncoder(list(t.columns), S, render=["top"])
    cols = {c: t[c].to_numpy() for c in t.columns}
    k = round(TRAIL_SECONDS / S.dt)
    assert 1 < k < 40
    for row in (k + 5, 40, 41):  # a full window, an episode's first row, its second
        block = enc.encode(cols, row, row + 1)["/top/image"]
        got = mpimg.imread(
            io.BytesIO(base64.b64decode(json.loads(block.messages[0].as_py())["data"])),
            format="png",
        )
        first = max(row - k + 1, 40 if row >= 40 else 0)
        trail = [(t["truth.ball.x"][i], t["truth.ball.y"][i]) for i in range(first, row + 1)]
        r = t.iloc[row]
        snap = Snapshot(
            (r["truth.learner.x"], r["truth.learner.y"], r["truth.learner.theta"]),
            (r["truth.ball.x"], r["truth.ball.y"]),
            (r["truth.agent.x"], r["truth.agent.y"], r["truth.agent.theta"]),
        )
        assert np.array_equal(
            np.rint(got[..., :3] * 255).astype(np.uint8), Renderer(S).top(snap, trail)
        ), row

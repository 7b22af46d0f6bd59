"""Logs from the simulator: contract columns, metadata, determinism, sample data, policies."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from cvatool import io
from cvatool.errors import ModelError, OptionError
from cvatool.sim import Settings, load_policy, run, scripted_policy
from cvatool.sim.final_obs import FINAL_OBS_KEY, final_observations
from cvatool.sim.sample_data import STRATEGIES, sample_log, view_fractions

SAMPLE = Path(__file__).resolve().parents[1] / "sample_data"


def test_explore_log_columns_and_metadata():
    log = run("explore", "stationary", episodes=2, steps=30, seed=4)
    t = log.table
    assert list(t.columns[:4]) == ["timestamp", "episode", "u.v", "u.phi"]
    truth = [
        f"truth.{k}"
        for k in (
            "learner.x",
            "learner.y",
            "learner.theta",
            "agent.x",
            "agent.y",
            "agent.theta",
            "ball.x",
            "ball.y",
            "ball.vx",
            "ball.vy",
        )
    ]
    assert list(t.columns[-13:]) == ["reward", "done", "truncated", *truth]
    assert (t[truth].dtypes == np.float64).all() and t["truncated"].dtype == bool
    assert log.agents == ["ball", "goal", "line", "agent"]
    assert log.outputs("goal") == [f"y.goal.{k}" for k in ("xl", "xr", "yul", "yur", "ybl", "ybr")]
    assert t["timestamp"].dtype == np.int64 and t["episode"].dtype == np.int64
    assert t["done"].dtype == bool
    assert (np.diff(t["timestamp"]) == round(Settings().dt * 1e9)).all()
    assert t.groupby("episode").size().tolist() == [30, 30]
    assert t["done"].tolist() == ([False] * 29 + [True]) * 2
    # explore episodes end at the step limit: every done is a truncation
    assert t["truncated"].tolist() == t["done"].tolist()
    # every command is one of the 7 actions, and held 2-8 steps
    pairs = set(zip(t["u.v"], t["u.phi"], strict=True))
    assert pairs <= {(1, 0), (1, 1), (1, -1), (0, 0), (-1, 0), (-1, 1), (-1, -1)}
    m = log.metadata
    assert m["cvatool.contract"] == "1"
    assert m["cvatool.sim.task"] == "explore" and m["cvatool.sim.opponent"] == "stationary"
    assert m["cvatool.sim.seed"] == "4"
    assert Settings.from_dict(json.loads(m["cvatool.sim.settings"])) == Settings()
    assert "y.*" in json.loads(m["cvatool.units"])


def test_no_opponent_no_agent_columns():
    log = run("shoot", "none", episodes=3, seed=0)
    assert log.agents == ["ball", "goal", "line"]
    t = log.table
    assert not [c for c in t.columns if c.startswith("truth.agent.")]
    last = t.groupby("episode").tail(1)
    assert last["done"].all()
    assert (t.groupby("episode").size() <= 300).all()


def test_truncated_tells_a_cut_from_a_goal():
    log = run("shoot", "none", episodes=200, seed=0, policy="scripted")
    t = log.table
    last = t[t["done"]]
    goals = last["reward"] == 1.0
    assert 0 < goals.sum() < len(last)
    # a goal terminates (not truncated); an episode without one is cut at shoot.max_steps
    assert not last.loc[goals, "truncated"].any()
    cut = last.loc[~goals]
    assert cut["truncated"].all()
    sizes = t.groupby("episode").size()
    assert (sizes[cut["episode"]] == Settings().shoot.max_steps).all()
    assert not t.loc[~t["done"], "truncated"].any()


def _wrap(a: np.ndarray) -> np.ndarray:
    return np.remainder(a + np.pi, 2 * np.pi) - np.pi


def test_truth_follows_the_kinematics_and_the_camera():
    s = Settings()
    log = run("explore", "stationary", episodes=4, steps=400, seed=2)
    t = log.table
    same = t["episode"].to_numpy()[1:] == t["episode"].to_numpy()[:-1]
    # the stationary opponent never moves within an episode
    for col in ("truth.agent.x", "truth.agent.y", "truth.agent.theta"):
        assert (t.groupby("episode")[col].nunique() == 1).all()
    # heading change of row t -> t+1 is the turn of row t's command at the explore gait:
    # 2 |v| speed tan(phi steer) / L * dt (NOTES 10); walls and the robots' contacts keep the turn
    v, phi = t["u.v"].to_numpy()[:-1], t["u.phi"].to_numpy()[:-1]
    g = s.learner_robot("explore")
    want = 2 * np.abs(v) * g.speed * np.tan(phi * np.radians(g.steer_deg)) / g.wheelbase * s.dt
    got = _wrap(np.diff(t["truth.learner.theta"].to_numpy()))
    np.testing.assert_allclose(got[same], want[same], atol=1e-9)
    # the ball's image position is the pinhole projection of its true centre (CameraGeometry)
    seen = t["y.ball.xc"].notna().to_numpy()
    assert seen.sum() > 50
    r = t[seen]
    dx = r["truth.ball.x"] - r["truth.learner.x"]
    dy = r["truth.ball.y"] - r["truth.learner.y"]
    th = r["truth.learner.theta"]
    ahead = np.cos(th) * dx + np.sin(th) * dy
    left = -np.sin(th) * dx + np.cos(th) * dy
    above = s.ball.radius - s.camera.height
    tilt = np.radians(s.camera.tilt_deg)
    zc = ahead * np.cos(tilt) + above * np.sin(tilt)
    yc = ahead * np.sin(tilt) - above * np.cos(tilt)
    fx = s.camera.width_px / 2 / np.tan(np.radians(s.camera.fov_h_deg) / 2)
    fy = s.camera.height_px / 2 / np.tan(np.radians(s.camera.fov_v_deg) / 2)
    x_img = s.camera.width_px / 2 - fx * left / zc
    y_img = s.camera.height_px / 2 + fy * yc / zc
    tol = 6 * s.camera.noise_px  # the features carry camera.noise_px of Gaussian noise
    assert np.abs(r["y.ball.xc"] - x_img).max() < tol
    assert np.abs(r["y.ball.yc"] - y_img).max() < tol


def test_same_seed_same_log():
    a = run("pass", episodes=3, steps=80, seed=11, policy="scripted")
    b = run("pass", episodes=3, steps=80, seed=11, policy="scripted")
    pd.testing.assert_frame_equal(a.table, b.table)
    assert a.metadata == b.metadata
    c = run("pass", episodes=3, steps=80, seed=12, policy="scripted")
    assert not a.table.equals(c.table)


def test_bad_arguments():
    with pytest.raises(OptionError, match="^episodes: 0 is not an integer >= 1$"):
        run(episodes=0)
    with pytest.raises(OptionError, match="^policy: 'no-such-policy': not"):
        run(policy="no-such-policy")


@pytest.mark.parametrize("strategy", STRATEGIES)
def test_sample_data_regenerates_identically(strategy):
    stored = io.read_log(SAMPLE / f"explore_{strategy}.mcap")
    fresh = sample_log(strategy)
    pd.testing.assert_frame_equal(stored.table, fresh.table)
    assert {k: v for k, v in stored.metadata.items() if k.startswith("cvatool.sim")} == {
        k: v for k, v in fresh.metadata.items() if k.startswith("cvatool.sim")
    }
    # objects are in full view a few % of the time (docs/notes.md, note 10: 5-20 % at the task
    # gait; at the slow identification gait the learner's heading wanders less, the goal is seen
    # 2 % of the time in the seed-0 logs)
    for agent, share in view_fractions(fresh).items():
        assert 0.01 <= share <= 0.30, (agent, share)


def test_sample_parquet_is_the_random_log():
    a = io.read_log(SAMPLE / "explore_random.parquet")
    b = io.read_log(SAMPLE / "explore_random.mcap")
    # the Parquet form also carries the ground truth and truncated (not yet in MCAP)
    extra = [c for c in a.table.columns if c not in b.table.columns]
    assert extra == ["truncated"] + [c for c in a.table.columns if c.startswith("truth.")]
    pd.testing.assert_frame_equal(a.table[list(b.table.columns)], b.table)
    pd.testing.assert_frame_equal(a.table, sample_log("random", truth=True).table)
    total = sum(p.stat().st_size for p in SAMPLE.iterdir())
    assert total < 12 * 2**20


def test_sample_mcap_bytes_are_reproducible(tmp_path):
    io.write_log(sample_log("stationary"), tmp_path / "x.mcap")
    # (if the log writer itself changed on purpose, `make sample-data` refreshes the files)
    assert (tmp_path / "x.mcap").read_bytes() == (SAMPLE / "explore_stationary.mcap").read_bytes()


def test_scripted_policy_drives_at_the_ball():
    obs = np.full((4, 12), np.nan)
    obs[:3, 0] = [20.0, 128.0, 240.0]
    assert scripted_policy(obs).tolist() == [1, 0, 2, 4]


def write_qtable(path, meta=True):
    table = pa.table(
        {
            "s.ball.xc": pa.array([0, 1, 1, -1], pa.int32()),
            "action": pa.array([0, 1, 2, 4], pa.int32()),
            "q": [0.1, 0.2, 0.9, 0.5],
        }
    )
    if meta:
        spec = {"features": ["y.ball.xc"], "edges": [[128.0]]}
        table = table.replace_schema_metadata({"cvatool.policy": json.dumps(spec)})
    pq.write_table(table, path)


def test_load_policy_is_greedy(tmp_path):
    write_qtable(tmp_path / "q.parquet")
    pol = load_policy(tmp_path / "q.parquet")
    obs = np.full((3, 12), np.nan)
    obs[:2, 0] = [10.0, 200.0]
    # x < 128 -> code 0 -> action 0; x >= 128 -> code 1 -> best q 0.9 is action 2; lost -> 4
    assert pol(obs).tolist() == [0, 2, 4]


def test_policy_opponent_and_learner(tmp_path):
    write_qtable(tmp_path / "q.parquet")
    log = run(
        "pass",
        f"policy:{tmp_path / 'q.parquet'}",
        episodes=2,
        steps=20,
        seed=0,
        policy=str(tmp_path / "q.parquet"),
    )
    assert len(log.table) <= 40


def test_load_policy_rejects_other_files(tmp_path):
    write_qtable(tmp_path / "q.parquet", meta=False)
    with pytest.raises(ModelError, match="cvatool.policy"):
        load_policy(tmp_path / "q.parquet")
    (tmp_path / "bad.parquet").write_bytes(b"nope")
    with pytest.raises(ModelError):
        load_policy(tmp_path / "bad.parquet")


class CountingPolicy:
    """A stateful batched policy (cvatool.rl's protocol): reset once, then step."""

    def __init__(self):
        self.resets = 0
        self.steps = 0

    def reset(self, obs, feature_names):
        self.resets += 1
        assert feature_names[0] == "y.ball.xc"
        return np.zeros(obs.shape[0], dtype=np.int64)

    def step(self, obs, ended, final_obs):
        self.steps += 1
        assert final_obs.shape == obs.shape and ended.shape == (obs.shape[0],)
        return np.full(obs.shape[0], 3, dtype=np.int64)


def test_stateful_policy_protocol():
    pol = CountingPolicy()
    log = run("explore", "none", episodes=2, steps=10, seed=0, policy=pol)
    assert pol.resets == 1 and pol.steps == 9
    t = log.table
    assert t["u.v"].tolist() == ([1.0] + [0.0] * 9) * 2


@pytest.mark.parametrize(
    ("task", "opponent", "policy"),
    [
        ("explore", "random", None),
        ("explore", "chaser", "random"),
        ("shoot", "none", "scripted"),
        ("pass", "chaser", None),
        ("explore", "none", "explore"),
    ],
)
def test_one_episode_on_the_scalar_world_is_the_batched_log(monkeypatch, task, opponent, policy):
    # a batch of one runs on SoccerEnv's scalar world: the same log as VecSoccerEnv(1)
    module = sys.modules["cvatool.sim.run"]
    fast = run(task, opponent, episodes=1, steps=250, seed=7, policy=policy)
    monkeypatch.setattr(module, "SCALAR_SINGLE", False)
    slow = run(task, opponent, episodes=1, steps=250, seed=7, policy=policy)
    final_fast, final_slow = (final_observations(x.metadata) for x in (fast, slow))
    assert final_fast is not None and final_slow is not None
    assert final_fast[0] == final_slow[0]
    np.testing.assert_allclose(final_fast[1], final_slow[1], rtol=0, atol=1e-9)
    key = FINAL_OBS_KEY
    assert {k: v for k, v in fast.metadata.items() if k != key} == {
        k: v for k, v in slow.metadata.items() if k != key
    }
    pd.testing.assert_frame_equal(fast.table, slow.table, rtol=0, atol=1e-9)

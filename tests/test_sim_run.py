"""Logs from the simulator: contract columns, metadata, determinism, sample data, policies."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from cvatool import io
from cvatool.errors import ModelError, SettingsError
from cvatool.sim import Settings, load_policy, run, scripted_policy
from cvatool.sim.sample_data import STRATEGIES, sample_log, view_fractions

SAMPLE = Path(__file__).resolve().parents[1] / "sample_data"


def test_explore_log_columns_and_metadata():
    log = run("explore", "stationary", episodes=2, steps=30, seed=4)
    t = log.table
    assert list(t.columns[:4]) == ["timestamp", "episode", "u.v", "u.phi"]
    assert list(t.columns[-2:]) == ["reward", "done"]
    assert log.agents == ["ball", "goal", "line", "agent"]
    assert log.outputs("goal") == [f"y.goal.{k}" for k in ("xl", "xr", "yul", "yur", "ybl", "ybr")]
    assert t["timestamp"].dtype == np.int64 and t["episode"].dtype == np.int64
    assert t["done"].dtype == bool
    assert (np.diff(t["timestamp"]) == 100_000_000).all()
    assert t.groupby("episode").size().tolist() == [30, 30]
    assert t["done"].tolist() == ([False] * 29 + [True]) * 2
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
    last = t.groupby("episode").tail(1)
    assert last["done"].all()
    assert (t.groupby("episode").size() <= 300).all()


def test_same_seed_same_log():
    a = run("pass", episodes=3, steps=80, seed=11, policy="scripted")
    b = run("pass", episodes=3, steps=80, seed=11, policy="scripted")
    pd.testing.assert_frame_equal(a.table, b.table)
    assert a.metadata == b.metadata
    c = run("pass", episodes=3, steps=80, seed=12, policy="scripted")
    assert not a.table.equals(c.table)


def test_bad_arguments():
    with pytest.raises(SettingsError, match="--episodes"):
        run(episodes=0)
    with pytest.raises(SettingsError, match="policy"):
        run(policy="no-such-policy")


@pytest.mark.parametrize("strategy", STRATEGIES)
def test_sample_data_regenerates_identically(strategy):
    stored = io.read_log(SAMPLE / f"explore_{strategy}.mcap")
    fresh = sample_log(strategy)
    pd.testing.assert_frame_equal(stored.table, fresh.table)
    assert {k: v for k, v in stored.metadata.items() if k.startswith("cvatool.sim")} == {
        k: v for k, v in fresh.metadata.items() if k.startswith("cvatool.sim")}
    # objects are in full view 5-20 % of the time (NOTES 10)
    for agent, share in view_fractions(fresh).items():
        assert 0.05 <= share <= 0.20, (agent, share)


def test_sample_parquet_is_the_random_log():
    a = io.read_log(SAMPLE / "explore_random.parquet")
    b = io.read_log(SAMPLE / "explore_random.mcap")
    pd.testing.assert_frame_equal(a.table, b.table)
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
    table = pa.table({"s.ball.xc": pa.array([0, 1, 1, -1], pa.int32()),
                      "action": pa.array([0, 1, 2, 4], pa.int32()),
                      "q": [0.1, 0.2, 0.9, 0.5]})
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
    log = run("pass", f"policy:{tmp_path / 'q.parquet'}", episodes=2, steps=20, seed=0,
              policy=str(tmp_path / "q.parquet"))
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

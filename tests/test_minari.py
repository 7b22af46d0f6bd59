"""Logs as Minari datasets and back (the optional extra cvatool[minari])."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from cvatool import io
from cvatool.cli import app
from cvatool.contract import Log
from cvatool.sim import ACTIONS, Settings, run
from cvatool.sim.final_obs import final_observations

minari = pytest.importorskip("minari")
pytest.importorskip("gymnasium")
from cvatool.rl import minari as cm  # noqa: E402


@pytest.fixture(scope="module")
def shoot_log(tmp_path_factory) -> tuple[Path, Log]:
    """Shoot episodes with goals (terminated) and time-outs (truncated)."""
    log = run("shoot", None, episodes=8, steps=120, seed=2, policy="scripted")
    done = log.table["done"].to_numpy()
    trunc = log.table["truncated"].to_numpy()
    assert (done & ~trunc).any() and trunc.any()  # both endings occur
    path = tmp_path_factory.mktemp("minari") / "shoot.parquet"
    io.write_log(log, path)
    return path, io.read_log(path)


def test_export_holds_the_transitions_and_the_final_observations(shoot_log, tmp_path) -> None:
    path, log = shoot_log
    done = cm.export_logs([path], "cvatool/shoot-v0", root=tmp_path)
    assert (done.episodes, done.steps, done.cut_episodes) == (8, len(log.table), [])
    recorded = final_observations(log.metadata)
    assert recorded is not None
    names, finals = recorded
    with cm.datasets_root(tmp_path):
        data = minari.load_dataset("cvatool/shoot-v0")
        assert (data.total_episodes, data.total_steps) == (8, len(log.table))
        assert str(data.action_space) == "Discrete(7)"
        for k, ep in enumerate(data.iterate_episodes()):
            rows = log.table[log.table["episode"] == k]
            n = len(rows)
            assert ep.observations.shape == (n + 1, len(names))
            np.testing.assert_array_equal(ep.observations[:n], rows[names].to_numpy())
            np.testing.assert_array_equal(ep.observations[n], finals[k])
            np.testing.assert_array_equal(
                ACTIONS[ep.actions].astype(float), rows[["u.v", "u.phi"]].to_numpy()
            )
            np.testing.assert_array_equal(ep.rewards, rows["reward"].to_numpy())
            trunc = rows["truncated"].to_numpy()
            np.testing.assert_array_equal(ep.truncations, trunc)
            np.testing.assert_array_equal(ep.terminations, rows["done"].to_numpy() & ~trunc)
            assert ep.terminations.sum() + ep.truncations.sum() == 1


def test_recover_environment_builds_the_logged_world(shoot_log, tmp_path) -> None:
    path, log = shoot_log
    cm.export_logs([path], "cvatool/shoot-v0", root=tmp_path)
    with cm.datasets_root(tmp_path):
        data = minari.load_dataset("cvatool/shoot-v0")
        env = data.recover_environment()
    inner = env.unwrapped.env
    assert inner.task == "shoot" and inner.opponent == "none" and inner.max_steps == 120
    assert inner.settings == Settings.from_dict(json.loads(log.metadata["cvatool.sim.settings"]))
    assert env.observation_space == data.observation_space
    obs, _ = env.reset(seed=0)
    assert obs.shape == data.observation_space.shape and np.isnan(obs).any()  # NaN kept
    _, reward, terminated, truncated, _ = env.step(0)
    assert isinstance(reward, float) and not truncated


def test_round_trip_gives_the_log_back(shoot_log, tmp_path) -> None:
    path, log = shoot_log
    r = CliRunner().invoke(
        app,
        [
            "minari",
            "export",
            str(path),
            "--id",
            "cvatool/shoot-v0",
            "--root",
            str(tmp_path),
            "--json",
        ],
    )
    assert r.exit_code == 0, r.stderr
    doc = json.loads(r.stdout)
    assert (doc["id"], doc["episodes"], doc["steps"]) == ("cvatool/shoot-v0", 8, len(log.table))
    back_path = tmp_path / "back.parquet"
    r = CliRunner().invoke(
        app, ["minari", "import", "cvatool/shoot-v0", "--root", str(tmp_path), "-o", str(back_path)]
    )
    assert r.exit_code == 0, r.stderr
    back = io.read_log(back_path)
    pd.testing.assert_frame_equal(back.table[list(log.table.columns)], log.table)
    assert back.metadata["cvatool.sim.final_obs"] == log.metadata["cvatool.sim.final_obs"]
    assert back.metadata["cvatool.sim.task"] == "shoot"
    # and again: the imported log exports to the same transitions
    assert cm.export_logs([back_path], "cvatool/shoot-again-v0", root=tmp_path).steps == len(
        log.table
    )


def test_a_log_without_final_observations_ends_each_episode_one_row_early(
    tmp_path, make_log
) -> None:
    log = make_log(rows=30, episodes=3)  # u.v, u.phi in {-1, 0, 1}: not all simulator actions
    path = tmp_path / "robot.parquet"
    io.write_log(log, path)
    r = CliRunner().invoke(
        app, ["minari", "export", str(path), "--id", "lab/robot-v1", "--root", str(tmp_path)]
    )
    assert r.exit_code == 0, r.stderr
    assert r.stderr.count("no final observation recorded") == 3
    with cm.datasets_root(tmp_path):
        data = minari.load_dataset("lab/robot-v1")
        assert data.total_steps == 27 and data.recover_environment is not None
        assert str(data.action_space).startswith("Box")
        for k, ep in enumerate(data.iterate_episodes()):
            rows = log.table[log.table["episode"] == k]
            np.testing.assert_array_equal(ep.observations, rows[["y.ball.xc", "y.ball.yc"]])
            np.testing.assert_array_equal(ep.actions, rows[["u.v", "u.phi"]].to_numpy()[:-1])
            assert ep.truncations[-1] and not ep.terminations.any()


def test_usage_errors(tmp_path, shoot_log) -> None:
    path, _ = shoot_log
    runner = CliRunner()
    r = runner.invoke(
        app, ["minari", "export", str(path), "--id", "no version", "--root", str(tmp_path)]
    )
    assert r.exit_code == 2 and "--id" in r.stderr
    r = runner.invoke(
        app,
        [
            "minari",
            "import",
            "cvatool/none-v0",
            "--root",
            str(tmp_path),
            "-o",
            str(tmp_path / "x.parquet"),
        ],
    )
    assert r.exit_code == 2 and not (tmp_path / "x.parquet").exists()
    assert (
        runner.invoke(
            app, ["minari", "export", str(path), "--id", "lab/shoot-v0", "--root", str(tmp_path)]
        ).exit_code
        == 0
    )
    r = runner.invoke(
        app, ["minari", "export", str(path), "--id", "lab/shoot-v0", "--root", str(tmp_path)]
    )
    assert r.exit_code == 2 and "exists already" in r.stderr

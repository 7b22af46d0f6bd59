"""Gymnasium's own checker on the soccer env (skipped without gymnasium)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

from cvatool.sim.gym import ENV_ID, GymSoccerEnv, NanBox, register  # noqa: E402


@pytest.mark.parametrize(("task", "opponent"), [("shoot", None), ("pass", None),
                                                ("explore", "random")])
def test_check_env(task, opponent):
    from gymnasium.utils.env_checker import check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(GymSoccerEnv(task=task, opponent=opponent), skip_render_check=True)


def test_registered_env_runs():
    register()
    register()  # idempotent
    env = gymnasium.make(ENV_ID, task="shoot", max_steps=5)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert np.isfinite(obs).all()
    raw = GymSoccerEnv(task="explore", opponent="none", missing=None)
    first = raw.reset(seed=1)[0]
    assert np.isnan(first).any() and raw.observation_space.contains(first)
    for _ in range(5):
        obs, r, te, tr, _ = env.step(env.action_space.sample())
    assert tr or te


def test_nan_box_accepts_nan_only():
    box = NanBox(low=0.0, high=1.0, shape=(2,), dtype=np.float64)
    assert box.contains(np.array([np.nan, 0.5]))
    assert not box.contains(np.array([np.nan, 2.0]))

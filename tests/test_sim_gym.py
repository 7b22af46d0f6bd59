"""Gymnasium's own checker on the soccer env (skipped without gymnasium)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

from cvatool.sim.gym import ENV_ID, GymSoccerEnv, NanBox, register  # noqa: E402


@pytest.mark.parametrize(
    ("task", "opponent"), [("shoot", None), ("pass", None), ("explore", "random")]
)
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


def test_check_env_renders():
    """Gymnasium's checker renders in the mode given and then in every declared mode."""
    from gymnasium.utils.env_checker import check_env

    register()
    env = gymnasium.make(ENV_ID, task="pass", render_mode="top", disable_env_checker=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)


def test_render_modes():
    from cvatool.sim.render import Renderer

    assert GymSoccerEnv.metadata["render_modes"] == ["rgb_array", "top"]
    env = GymSoccerEnv(task="explore", opponent="random", render_mode="rgb_array")
    assert env.metadata["render_fps"] == pytest.approx(1 / env.env.settings.dt)
    env.reset(seed=4)
    for _ in range(20):
        env.step(env.action_space.sample())
    frame = env.render()
    assert frame is not None
    cam = env.env.settings.camera
    assert frame.shape == (cam.height_px, cam.width_px, 3) and frame.dtype == np.uint8
    # the frame is the renderer's picture of the env's current state, and a fresh array
    assert np.array_equal(frame, Renderer(env.env.settings).camera(env.env.snapshot()))
    assert env.render() is not frame
    top = GymSoccerEnv(task="shoot", render_mode="top")
    top.reset(seed=0)
    first = top.render()
    assert first is not None
    for _ in range(5):
        top.step(3)  # stand still: only the rolling ball moves, leaving a trail
    again = top.render()
    assert again is not None
    assert first.shape[2] == 3 and not np.array_equal(first, again)
    assert top._trail is not None and len(top._trail) == 6


def test_unknown_render_mode_is_a_clear_error():
    from cvatool.errors import SettingsError

    with pytest.raises(SettingsError, match="render_mode 'human' is not one of 'rgb_array', 'top'"):
        GymSoccerEnv(render_mode="human")


def test_render_without_mode_warns_and_returns_none():
    env = GymSoccerEnv(task="shoot")
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None


def test_make_with_rgb_array_list_collects_frames():
    register()
    env = gymnasium.make(ENV_ID, task="shoot", max_steps=5, render_mode="rgb_array_list")
    env.reset(seed=0)
    for _ in range(3):
        env.step(0)
    frames = env.render()
    assert len(frames) == 4 and frames[0].shape == (240, 256, 3)

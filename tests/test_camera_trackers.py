"""experiments/camera_trackers.py against the simulator's own camera and laws.

The trackers are a probe (docs/learning-experiments.md, round 9), but their
figures are only worth something if the geometry is right: the floor point
must invert the camera's projection, a goal fix must find the robot where it
is, and the ball's prediction must be the world's rolling friction.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from cvatool import sim
from cvatool.sim._actions import STOP, arc_table
from cvatool.sim.camera import CameraGeometry, observe, project
from cvatool.sim.world import World

SCRIPT = Path(__file__).resolve().parents[1] / "experiments" / "camera_trackers.py"


@pytest.fixture(scope="module")
def trackers() -> ModuleType:
    spec = importlib.util.spec_from_file_location("_camera_trackers_test", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _settings(noise: float = 0.0) -> sim.Settings:
    return sim.Settings().with_overrides([f"camera.noise_px={noise}"])


def test_the_floor_point_inverts_the_cameras_projection(trackers: ModuleType) -> None:
    s = _settings()
    camera = trackers.FloorCamera(s)
    rng = np.random.default_rng(0)
    ahead, left = rng.uniform(0.3, 3.0, 200), rng.uniform(-1.0, 1.0, 200)
    geom = CameraGeometry.from_settings(s)
    one = np.ones(1)
    x, y, inside = project(
        geom, ahead[None], left[None], np.full(200, s.ball.radius), 0 * one, 0 * one, one, 0 * one
    )
    ok = inside[0]
    assert ok.sum() > 50
    back = camera.point(x[0, ok], y[0, ok], s.ball.radius)
    np.testing.assert_allclose(back[:, 0], ahead[ok], atol=1e-9)
    np.testing.assert_allclose(back[:, 1], left[ok], atol=1e-9)


def test_a_goal_fix_finds_the_robot_where_it_is(trackers: ModuleType) -> None:
    s = _settings()
    geom = CameraGeometry.from_settings(s)
    rng = np.random.default_rng(1)
    n = 400
    x, y = rng.uniform(-0.5, 1.2, n), rng.uniform(-0.8, 0.8, n)
    th = np.arctan2(-y, s.field.length / 2 - x) + rng.uniform(-0.3, 0.3, n)
    cam = observe(
        geom, rng, (x, y, np.cos(th), np.sin(th)), (np.full(n, 9.0), np.zeros(n)), None, False
    )
    cols = trackers.columns(sim.feature_names(False))
    est = trackers.WorldTracker(n, s, "shoot", 0.8, 0.5)
    est.forget(np.arange(n))
    est.measure(np.arange(n), cam, cols)
    seen = np.isfinite(cam[:, cols["xl"]])
    assert seen.sum() > 100 and (est.located == seen).all()
    w = est.world
    # noiseless: exact, the posts' mean columns included
    np.testing.assert_allclose(w.rx[seen, 0], x[seen], atol=1e-9)
    np.testing.assert_allclose(w.ry[seen, 0], y[seen], atol=1e-9)
    np.testing.assert_allclose(trackers.wrap(w.th[seen, 0] - th[seen]), 0, atol=1e-9)


def test_the_ball_rolls_and_the_robot_drives_as_the_world_says(trackers: ModuleType) -> None:
    s = _settings()
    fwd, left, dth = arc_table(s)
    t = trackers.BallTracker(7, s, (fwd, left, dth), 0.8, 0.5)
    t.forget(np.arange(7))
    t.world.set_ball(np.arange(7), *(np.full(7, v) for v in (0.5, 0.2, -0.4, 0.15)))
    world = World(7, 1, s)
    world.set_robot(np.arange(7), 0, np.zeros(7), np.zeros(7), np.zeros(7))
    world.set_ball(np.arange(7), *(np.full(7, v) for v in (0.5, 0.2, -0.4, 0.15)))
    actions = np.arange(7)
    for _ in range(30):  # 6 s: the ball comes to rest within it (0.43 m/s at 0.1 m/s^2)
        t.move(actions)
        world.move_robots(actions[:, None])
        world.roll_ball()
    np.testing.assert_allclose(t.world.bx, world.bx, atol=1e-12)
    np.testing.assert_allclose(t.world.by, world.by, atol=1e-12)
    assert (t.world.bvx == 0).all() and (t.world.bvy == 0).all() and world.bvx[0] == 0
    np.testing.assert_allclose(t.pose[:, 0], world.rx[:, 0], atol=1e-12)
    np.testing.assert_allclose(t.pose[:, 1], world.ry[:, 0], atol=1e-12)
    np.testing.assert_allclose(trackers.wrap(t.pose[:, 2] - world.th[:, 0]), 0, atol=1e-12)
    assert t.pose[STOP, 0] == 0

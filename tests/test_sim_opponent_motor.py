"""The opponent's own motor settings (``opponent.speed``, ``opponent.steer_deg``).

Unset (the default) they mean "as ``robot.*``" and change nothing; set, they
change the opponent's speed and turning radius and nothing of the learner's.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from cvatool.errors import SettingsError
from cvatool.sim import Settings, SoccerEnv, VecSoccerEnv
from cvatool.sim.agents import FORWARD, LEFT, RIGHT
from cvatool.sim.settings import valid_keys
from cvatool.sim.world import World, arc_table

SLOW = Settings().with_overrides(["opponent.speed=0.15", "opponent.steer_deg=5"])


def radius(steer_deg: float, wheelbase: float = 0.2) -> float:
    """Turning radius ``L / (2 tan(steer))`` of every turning action (m)."""
    return wheelbase / (2 * math.tan(math.radians(steer_deg)))


def two_robots(settings: Settings) -> World:
    """Learner at (-1, -0.3) and opponent at (1, 0.3), both heading +y, far apart."""
    w = World(1, 2, settings)
    idx = np.array([0])
    w.set_robot(idx, 0, np.array([-1.0]), np.array([-0.3]), np.array([math.pi / 2]))
    w.set_robot(idx, 1, np.array([1.0]), np.array([0.3]), np.array([math.pi / 2]))
    return w


def drive(w: World, actions: tuple[int, int], steps: int) -> np.ndarray:
    """Poses ``(steps, 2 robots, (x, y, theta))`` after each step."""
    out = []
    for _ in range(steps):
        assert not w.move_robots(np.array([actions]))[0]
        out.append(np.stack([w.rx[0], w.ry[0], w.th[0]], axis=1))
    return np.array(out)


def test_defaults_are_unset_and_leave_the_settings_json_unchanged():
    s = Settings()
    assert s.opponent.speed is None and s.opponent.steer_deg is None
    assert s.opponent_robot() is s.robot
    assert "speed" not in s.to_dict()["opponent"]
    assert "steer_deg" not in json.loads(s.to_json())["opponent"]
    assert {"opponent.speed", "opponent.steer_deg"} <= set(valid_keys())


def test_set_parse_none_and_roundtrip():
    assert (SLOW.opponent.speed, SLOW.opponent.steer_deg) == (0.15, 5.0)
    r = SLOW.opponent_robot()
    assert (r.speed, r.steer_deg, r.wheelbase) == (0.15, 5.0, SLOW.robot.wheelbase)
    assert (SLOW.robot.speed, SLOW.robot.steer_deg) == (0.3, 10.0)
    assert Settings.from_dict(json.loads(SLOW.to_json())) == SLOW
    assert SLOW.with_overrides(["opponent.speed=none", "opponent.steer_deg=None"]) == Settings()
    assert SLOW.with_overrides({"opponent.speed": None, "opponent.steer_deg": None}) == Settings()
    only = Settings().with_overrides(["opponent.steer_deg=20"]).opponent_robot()
    assert (only.speed, only.steer_deg) == (0.3, 20.0)


@pytest.mark.parametrize(
    "item",
    ["opponent.speed=fast", "opponent.speed=-0.1", "opponent.steer_deg=90", "opponent.speed=nan"],
)
def test_bad_values_are_rejected(item):
    with pytest.raises(SettingsError, match="opponent"):
        Settings().with_overrides([item])


def test_overrides_equal_to_robot_values_change_nothing():
    same = Settings().with_overrides(["opponent.speed=0.3", "opponent.steer_deg=10"])
    for k in range(3):
        np.testing.assert_array_equal(
            arc_table(same, same.opponent_robot())[k], arc_table(Settings())[k]
        )
    a = VecSoccerEnv(2, task="explore", opponent="random", seed=5)
    b = VecSoccerEnv(2, task="explore", opponent="random", settings=same, seed=5)
    oa, _ = a.reset()
    ob, _ = b.reset()
    rng = np.random.default_rng(1)
    for _ in range(200):
        act = rng.integers(0, 7, size=2)
        oa, *_ = a.step(act)
        ob, *_ = b.step(act)
    np.testing.assert_array_equal(oa, ob)
    np.testing.assert_array_equal(a.world.rx, b.world.rx)


@pytest.mark.parametrize("action", [LEFT, RIGHT])
def test_override_changes_the_opponents_radius_and_speed_only(action):
    steps, dt = 8, SLOW.dt
    slow = drive(two_robots(SLOW), (action, action), steps)
    default = drive(two_robots(Settings()), (action, action), steps)
    # the learner's path is the default one, bit for bit
    np.testing.assert_array_equal(slow[:, 0], default[:, 0])
    for poses, speed, steer in (
        (slow[:, 1], 0.15, 5.0),
        (default[:, 1], 0.3, 10.0),
        (slow[:, 0], 0.3, 10.0),
    ):
        rad = radius(steer)
        sign = 1.0 if action == LEFT else -1.0
        x0, y0, th0 = poses[0]
        # the centre of the circle, from the first pose: R to the turn's side
        cx, cy = x0 - sign * rad * math.sin(th0), y0 + sign * rad * math.cos(th0)
        np.testing.assert_allclose(np.hypot(poses[:, 0] - cx, poses[:, 1] - cy), rad, atol=1e-12)
        # heading rate speed / R
        dth = np.diff(np.unwrap(poses[:, 2]))
        np.testing.assert_allclose(dth, sign * speed / rad * dt, rtol=1e-12)


def test_override_straight_speed():
    steps = 5
    poses = drive(two_robots(SLOW), (FORWARD, FORWARD), steps)
    np.testing.assert_allclose(np.diff(poses[:, 1, 1]), 0.15 * SLOW.dt, rtol=1e-12)
    np.testing.assert_allclose(np.diff(poses[:, 0, 1]), 0.3 * SLOW.dt, rtol=1e-12)
    np.testing.assert_allclose(poses[:, :, 0], [[-1.0, 1.0]] * steps, atol=1e-12)


@pytest.mark.parametrize(
    ("task", "opponent"),
    [
        ("explore", "random"),
        ("explore", "forward-left"),
        ("pass", "chaser"),
    ],
)
def test_single_env_follows_the_batched_code_under_the_override(task, opponent):
    s = SLOW.with_overrides(["robot.speed=0.2", "robot.steer_deg=7"])
    single = SoccerEnv(task=task, opponent=opponent, settings=s, max_steps=300)
    vec = VecSoccerEnv(1, task=task, opponent=opponent, settings=s, seed=3, max_steps=300)
    o1, _ = single.reset(seed=3)
    o2, _ = vec.reset()
    np.testing.assert_array_equal(o1, o2[0])
    rng = np.random.default_rng(0)
    for _ in range(300):
        a = int(rng.integers(7))
        o1, r1, te1, tr1, _ = single.step(a)
        o2, r2, te2, tr2, info = vec.step([a])
        np.testing.assert_allclose(o1, info["final_obs"][0], rtol=0, atol=1e-9)
        assert (r1, te1, tr1) == (r2[0], te2[0], tr2[0])
        if te1 or tr1:
            break
        # the opponent's pose too (vec has not reset: the episode goes on)
        for name in ("rx", "ry", "th"):
            np.testing.assert_allclose(
                getattr(single.world, name), getattr(vec.world, name), rtol=0, atol=1e-9
            )

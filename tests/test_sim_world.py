"""Physics of the soccer world against hand-worked values (cvatool.sim.world)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cvatool.errors import SettingsError
from cvatool.sim import ACTIONS, InvalidActionError, Settings, action_id
from cvatool.sim.world import World, arc_table, check_actions

S = Settings().with_overrides(["dt=0.1"])  # the hand-worked values below use 0.1 s
RADIUS = 0.2 / (2 * math.tan(math.radians(10)))  # L / (2 tan 10 deg) = 0.567 m


def one_robot(x: float = 0.0, y: float = 0.0, th: float = 0.0, settings: Settings = S) -> World:
    w = World(1, 1, settings)
    idx = np.array([0])
    w.set_robot(idx, 0, np.array([x]), np.array([y]), np.array([th]))
    w.set_ball(idx, np.array([1.5]), np.array([1.0]), np.zeros(1), np.zeros(1))
    return w


def drive(w: World, a: int, steps: int) -> np.ndarray:
    path = []
    for _ in range(steps):
        w.move_robots(np.array([[a]]))
        path.append((w.rx[0, 0], w.ry[0, 0], w.th[0, 0]))
    return np.array(path)


def test_seven_actions_in_design_order():
    assert ACTIONS.tolist() == [[1, 0], [1, 1], [1, -1], [0, 0], [-1, 0], [-1, 1], [-1, -1]]
    for i, (v, phi) in enumerate(ACTIONS.tolist()):
        assert action_id(v, phi) == i


@pytest.mark.parametrize("phi", [1, -1])
def test_stopped_steering_is_rejected(phi):
    with pytest.raises(InvalidActionError, match="does not exist"):
        action_id(0, phi)


def test_bad_action_ids_are_rejected():
    with pytest.raises(InvalidActionError):
        check_actions([7], 1)
    with pytest.raises(InvalidActionError):
        check_actions([0, 1], 1)
    assert check_actions([6.0], 1).tolist() == [6]


@pytest.mark.parametrize("a", [1, 2, 5, 6])
def test_turning_radius_of_each_steering_command(a):
    # the path of a turning action stays on a circle of radius L / (2 tan 10 deg)
    w = one_robot(-1.0, 0.0, 0.0)
    path = drive(w, a, 40)
    v, phi = ACTIONS[a]
    # centre of the circle: where omega * rot90(velocity) points, left of the start
    # for (1, 1) and (-1, -1), right of it for (1, -1) and (-1, 1)
    cx, cy = -1.0, v * phi * RADIUS
    r = np.hypot(path[:, 0] - cx, path[:, 1] - cy)
    np.testing.assert_allclose(r, RADIUS, rtol=1e-9)
    # phi = +1 turns left (counter-clockwise) going forward and back alike
    dth = np.unwrap(path[:, 2])[-1]
    assert np.sign(dth) == phi
    assert dth == pytest.approx(phi * 40 * 0.1 * 0.3 / RADIUS)
    # going back, the robot moves backwards along -x first
    assert np.sign(path[0, 0] + 1.0) == v


@pytest.mark.parametrize(("a", "sign"), [(0, 1), (4, -1)])
def test_straight_lines(a, sign):
    w = one_robot(0.0, 0.0, math.radians(30))
    path = drive(w, a, 10)
    d = sign * 0.3 * 0.1 * np.arange(1, 11)
    np.testing.assert_allclose(path[:, 0], d * math.cos(math.radians(30)), atol=1e-12)
    np.testing.assert_allclose(path[:, 1], d * math.sin(math.radians(30)), atol=1e-12)
    np.testing.assert_allclose(path[:, 2], math.radians(30))


def test_stop_does_not_move():
    w = one_robot(0.3, -0.2, 1.0)
    path = drive(w, 3, 5)
    np.testing.assert_allclose(path, [[0.3, -0.2, 1.0]] * 5)


def test_turn_rate_is_linear_in_phi():
    _, _, dth = arc_table(S)
    w = 2 * 0.3 * math.tan(math.radians(10)) / 0.2 * 0.1
    np.testing.assert_allclose(dth, ACTIONS[:, 1] * w)


def test_robot_stays_inside_the_walls():
    w = one_robot(1.7, 0.0, 0.0)
    path = drive(w, 0, 50)
    assert path[:, 0].max() == pytest.approx(2.0 - 0.15)


def test_robots_never_overlap_and_collisions_are_flagged():
    w = World(1, 2, S)
    i = np.array([0])
    w.set_robot(i, 0, np.array([0.0]), np.array([0.0]), np.array([0.0]))
    w.set_robot(i, 1, np.array([0.5]), np.array([0.0]), np.array([math.pi]))
    flags = [bool(w.move_robots(np.array([[0, 0]]))[0]) for _ in range(10)]
    assert flags == [False] * 3 + [True] * 7
    assert w.rx[0, 1] - w.rx[0, 0] >= 0.3


def ball_only(x, y, vx, vy, settings=S):
    w = World(1, 1, settings)
    i = np.array([0])
    w.set_robot(i, 0, np.array([-1.5]), np.array([1.0]), np.array([0.0]))
    w.set_ball(i, np.array([x]), np.array([y]), np.array([vx]), np.array([vy]))
    return w


def test_ball_decelerates_at_the_friction_rate_to_rest():
    w = ball_only(-1.0, 0.0, 0.5, 0.0)
    speeds, xs = [], []
    for _ in range(70):
        w.roll_ball()
        speeds.append(w.bvx[0])
        xs.append(w.bx[0])
    np.testing.assert_allclose(speeds[:49], 0.5 - 0.01 * np.arange(1, 50), atol=1e-12)
    assert speeds[-1] == 0.0 and w.bvy[0] == 0.0
    # at rest after v^2 / (2 a) = 1.25 m
    assert xs[-1] == pytest.approx(-1.0 + 0.5**2 / (2 * 0.1))


def test_wall_bounce_with_restitution():
    w = ball_only(0.0, 1.15, 0.0, 0.5)
    w.roll_ball()
    w.walls()
    # 1.15 + 0.0495 = 1.1995 < 1.2: not yet
    assert w.bvy[0] == pytest.approx(0.49)
    w.roll_ball()
    w.walls()
    assert w.bvy[0] == pytest.approx(-0.6 * 0.48)
    assert w.by[0] <= 1.3 - 0.1


def test_goal_only_inside_the_mouth():
    w = ball_only(1.85, 0.2, 0.6, 0.0)
    goals = []
    for _ in range(5):
        w.roll_ball()
        goals.append(bool(w.walls()[0]))
    assert goals.index(True) == 2  # 1.85 + 0.0595 + 0.0585 = 1.968; + 0.0575 > 2.0
    w = ball_only(1.85, 0.7, 0.6, 0.0)
    for _ in range(5):
        w.roll_ball()
        assert not w.walls()[0]
    assert w.bvx[0] < 0


def test_kick_along_the_contact_normal():
    # ball at rest 0.29 m ahead of a robot driving forward at 0.3 m/s: its front
    # (0.15 m) reaches 0.18 m (gap 0.11 > r), then 0.21 m (gap 0.08 < r: contact)
    w = ball_only(0.29, 0.0, 0.0, 0.0)
    w.set_robot(np.array([0]), 0, np.array([0.0]), np.array([0.0]), np.array([0.0]))
    touched = []
    for _ in range(2):
        w.move_robots(np.array([[0]]))
        w.roll_ball()
        touched.append(bool(w.kick()[0, 0]))
    assert touched == [False, True]
    # relative normal velocity -0.3 reversed with e = 0.8: ball at 0.3 + 0.8 * 0.3
    assert w.bvx[0] == pytest.approx(0.54)
    assert w.bvy[0] == pytest.approx(0.0)
    assert w.bx[0] == pytest.approx(0.06 + 0.15 + 0.1)


def test_rolling_ball_bounces_off_a_standing_robot():
    w = ball_only(-0.3, 0.0, 0.5, 0.0)
    w.set_robot(np.array([0]), 0, np.array([0.0]), np.array([0.0]), np.array([math.pi / 2]))
    for _ in range(10):
        w.move_robots(np.array([[3]]))
        w.roll_ball()
        if w.kick()[0, 0]:
            break
    assert w.bvx[0] < 0
    assert w.bvx[0] == pytest.approx(-0.8 * (0.5 - 0.01 * (_ + 1)))


def test_actuator_lag_is_a_first_order_response():
    # from rest, forward at once: the speed relaxes as s (1 - exp(-t / tau)), so one step
    # covers s (dt - tau (1 - exp(-dt / tau)))
    tau = 0.15
    w = one_robot(-1.0, 0.0, 0.0, S.with_overrides([f"robot.lag={tau}"]))
    path = drive(w, 0, 2)
    s, dt = S.robot.speed, S.dt
    first = s * (dt - tau * (1 - math.exp(-dt / tau)))
    assert path[0, 0] + 1.0 == pytest.approx(first, rel=1e-12)
    # the second step starts at s (1 - a) with a = exp(-dt / tau)
    a = math.exp(-dt / tau)
    second = s * dt - s * a * tau * (1 - a)
    assert path[1, 0] - path[0, 0] == pytest.approx(second, rel=1e-12)


def test_slip_factors_have_the_set_spread_and_memory():
    s = S.with_overrides(["robot.slip_speed=0.2", "robot.slip_time=0.5"])
    w = World(256, 1, s, rng=np.random.default_rng(0))
    i = np.arange(256)
    w.set_robot(i, 0, np.zeros(256), np.zeros(256), np.zeros(256))
    xs = []
    for _ in range(200):
        w.move_robots(np.zeros((256, 1), dtype=np.int64))
        xs.append(w.slip_s[:, 0].copy())  # (the walls stop the robots, not the slip)
    x = np.array(xs)
    assert x.std() == pytest.approx(0.2, rel=0.05)
    # Ornstein-Uhlenbeck: correlation exp(-dt / slip_time) between steps
    r = np.corrcoef(x[:-1].ravel(), x[1:].ravel())[0, 1]
    assert r == pytest.approx(math.exp(-0.1 / 0.5), abs=0.02)


@pytest.mark.parametrize("key", ["robot.lag", "robot.slip_speed", "robot.slip_yaw"])
def test_physical_effects_must_be_non_negative(key):
    with pytest.raises(SettingsError, match=f"setting {key} must be >= 0"):
        Settings().with_overrides([f"{key}=-0.1"])

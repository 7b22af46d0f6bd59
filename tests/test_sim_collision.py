"""The collision rule (``robot.collision_rule``, issue 16) against hand-worked moves and the
ground truth of simulated logs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cvatool.errors import SettingsError
from cvatool.sim import Settings, SoccerEnv, VecSoccerEnv, run
from cvatool.sim.world import World

RADIUS = 0.2 / (2 * math.tan(math.radians(10)))  # turning radius at the defaults, 0.567 m
OLD = Settings().with_overrides(["robot.collision_rule=cancel-both"])


def pair(
    settings: Settings, learner: tuple[float, float, float], opponent: tuple[float, float, float]
) -> World:
    w = World(1, 2, settings)
    i = np.array([0])
    for r, (x, y, th) in enumerate((learner, opponent)):
        w.set_robot(i, r, np.array([x]), np.array([y]), np.array([th]))
    return w


def test_the_default_rule_and_its_values():
    assert Settings().robot.collision_rule == "cancel-approach"
    with pytest.raises(
        SettingsError, match="collision_rule must be one of cancel-approach, cancel-both"
    ):
        Settings().with_overrides(["robot.collision_rule=bounce"])


def test_head_on_approach_stops_at_the_gap():
    w = pair(Settings(), (0.0, 0.0, 0.0), (0.32, 0.0, 0.0))
    flags = [bool(w.move_robots(np.array([[0, 3]]))[0]) for _ in range(3)]
    assert flags == [True] * 3
    # the whole move was along the line of centres, towards the other: cancelled
    assert w.rx[0, 0] == 0.0 and w.ry[0, 0] == 0.0 and w.rvx[0, 0] == 0.0


def test_a_turning_robot_in_contact_keeps_its_turn_and_sideways_motion():
    # forward-left from heading 0, the other robot straight ahead in contact
    w = pair(Settings(), (0.0, 0.0, 0.0), (0.30, 0.0, 0.0))
    assert w.move_robots(np.array([[1, 3]]))[0]
    dth = Settings().robot.speed * Settings().dt / RADIUS  # arc length over radius
    # the forward part (towards the other) is removed, the leftward part of the arc kept
    np.testing.assert_allclose(w.rx[0, 0], 0.0, atol=1e-15)
    np.testing.assert_allclose(w.ry[0, 0], RADIUS * (1 - math.cos(dth)), rtol=1e-12)
    np.testing.assert_allclose(w.th[0, 0], dth, rtol=1e-12)


@pytest.mark.parametrize(("settings", "escapes"), [(Settings(), True), (OLD, False)])
def test_a_circling_opponent_pressed_on_the_learner(settings, escapes):
    # the opponent faces the stopped learner in contact and keeps (1, 1): car steering turns
    # only while driving, so under cancel-both it never gets away
    w = pair(settings, (0.0, 0.0, 0.0), (0.30, 0.0, math.pi))
    start = (w.rx[0, 1], w.ry[0, 1], w.th[0, 1])
    for _ in range(50):
        w.move_robots(np.array([[3, 1]]))
    d = math.hypot(w.rx[0, 1] - w.rx[0, 0], w.ry[0, 1] - w.ry[0, 0])
    assert d >= 0.30 - 1e-12  # never overlapping
    if escapes:
        assert d > 0.6
    else:
        assert (w.rx[0, 1], w.ry[0, 1]) == start[:2]
        assert math.cos(w.th[0, 1]) == pytest.approx(math.cos(start[2]), abs=1e-15)


def _moving_share(strategy: str, settings: Settings, policy: str) -> np.ndarray:
    """Per episode: share of steps in which the opponent's true position changed."""
    log = run("explore", strategy, episodes=16, steps=500, seed=3, settings=settings, policy=policy)
    t = log.table
    moved = []
    for _, ep in t.groupby("episode"):
        step = np.hypot(np.diff(ep["truth.agent.x"]), np.diff(ep["truth.agent.y"]))
        moved.append(float((step > 1e-9).mean()))
    return np.array(moved)


@pytest.mark.parametrize("strategy", ["forward-left", "forward-right"])
@pytest.mark.parametrize("policy", ["random", "explore"])
def test_circlers_keep_moving_beside_a_random_learner(strategy, policy):
    new = _moving_share(strategy, Settings(), policy)
    assert new.min() >= 0.95, new
    # the same episodes under the old rule lock some circlers (so the check can fail)
    old = _moving_share(strategy, OLD, policy)
    assert old.min() < 0.9, old


@pytest.mark.parametrize("settings", [Settings(), OLD])
def test_single_env_follows_the_batched_code_through_collisions(settings):
    single = SoccerEnv(task="explore", opponent="forward-left", settings=settings, max_steps=400)
    vec = VecSoccerEnv(
        1, task="explore", opponent="forward-left", settings=settings, seed=5, max_steps=400
    )
    single.reset(seed=5)
    vec.reset()
    for env_world in (single.world, vec.world):  # start in contact, facing each other
        env_world.set_robot(np.array([0]), 0, np.array([0.0]), np.array([0.0]), np.array([0.0]))
        env_world.set_robot(np.array([0]), 1, np.array([0.3]), np.array([0.0]), np.array([math.pi]))
    rng = np.random.default_rng(1)
    collisions = 0
    for _ in range(400):
        a = int(rng.choice([0, 1, 2]))  # forward actions: into the opponent again and again
        o1, _, _, tr1, info1 = single.step(a)
        o2, _, _, tr2, info2 = vec.step([a])
        np.testing.assert_allclose(o1, info2["final_obs"][0], rtol=0, atol=1e-9)
        assert info1["collision"] == info2["collision"][0]
        collisions += info1["collision"]
        if tr1:
            break
    assert collisions > 0

"""The oracle (cvatool.sim.oracle): its ball-path prediction, its pose table, its plans."""

import math

import numpy as np
import pytest

from cvatool import sim
from cvatool.errors import OptionError
from cvatool.sim.oracle import OraclePolicy, kick_pose_costs, predict_ball
from cvatool.sim.world import STOP


def test_ball_path_prediction_is_the_simulators():
    # the ball rolls into the side wall and bounces; the learner stands in a far corner
    env = sim.VecSoccerEnv(3, task="shoot", seed=0)
    env.reset()
    w = env.world
    w.set_robot(np.arange(3), 0, np.full(3, -1.7), np.full(3, -1.1), np.zeros(3))
    w.set_ball(
        np.arange(3),
        np.array([-1.0, 1.0, 0.0]),
        np.array([0.0, 0.0, 0.9]),
        np.array([0.5, 0.9, 0.0]),
        np.array([0.0, 0.1, 0.6]),
    )
    start = (w.bx.copy(), w.by.copy(), w.bvx.copy(), w.bvy.copy())
    xs, ys, goal_tick = predict_ball(env.settings, *start, 40)
    for t in range(40):
        _, _, te, tr, info = env.step(np.full(3, STOP))
        if te[1] or info["goal"][1]:
            break
        np.testing.assert_allclose([w.bx, w.by], [xs[t], ys[t]], rtol=0, atol=1e-12)
    # ball 1 goes straight at the goal's mouth (x = 2 m, |y| < 0.5 m) and scores
    assert goal_tick[0] == 0 and goal_tick[1] > 0 and goal_tick[2] == 0
    assert te[1] and t + 1 == goal_tick[1]
    # by hand: ball 0 at 0.5 m/s, decelerating at 0.1 m/s^2, stops after 5 s (25 ticks of
    # 0.2 s) and 0.5^2 / (2 * 0.1) = 1.25 m further, at x = 0.25 m
    assert xs[24, 0] == pytest.approx(0.25, abs=1e-12) and xs[23, 0] < 0.25
    # ball 2 bounced off the side wall (its centre no closer than a radius to it)
    assert ys[:, 2].max() <= 1.2 + 1e-12 and ys[-1, 2] < ys[:, 2].max()


def test_pose_table_by_hand():
    s = sim.Settings()
    table = kick_pose_costs(s)
    # behind the ball facing it, its front 0.05 m from the ball: the kick pose (0 ticks)
    x0 = -(s.robot.length / 2 + s.ball.radius) - 0.05
    assert table.lookup(np.array([x0]), np.array([0.0]), np.array([0.0]))[0] == 0.0
    # 0.45 m further back: (0.45 - 0.3) m to drive at 0.06 m a tick, in holds of 3 ticks
    far = table.lookup(np.array([x0 - 0.45]), np.array([0.0]), np.array([0.0]))[0]
    assert 3 <= far <= 6
    # facing away costs more than facing the ball; in front of the ball more still
    away = table.lookup(np.array([x0 - 0.45]), np.array([0.0]), np.array([math.pi]))[0]
    front = table.lookup(np.array([0.6]), np.array([0.0]), np.array([math.pi]))[0]
    assert far < away < 1000 and away < front < 1000


def test_oracle_pushes_a_resting_ball_into_the_goal():
    env = sim.VecSoccerEnv(1, task="shoot", seed=0)
    obs, _ = env.reset()
    w = env.world
    w.set_ball(np.array([0]), np.array([0.6]), np.array([0.3]), np.zeros(1), np.zeros(1))
    w.set_robot(np.array([0]), 0, np.array([-0.6]), np.array([-0.4]), np.array([0.0]))
    pol = OraclePolicy(env)
    a = pol.reset(obs, env.feature_names)
    for _ in range(150):
        obs, r, te, tr, _ = env.step(a)
        if te[0] or tr[0]:
            break
        a = pol.step(obs, te | tr, None)
    assert te[0] and r[0] == 1.0


def test_oracle_is_a_policy_of_sim_run_and_evaluate():
    from cvatool.rl.evaluate import evaluate_named_policy

    log = sim.run("pass", episodes=2, seed=1, policy="oracle")
    assert log.metadata["cvatool.sim.policy"] == "oracle"
    ev, task = evaluate_named_policy("oracle", task="shoot", episodes=20, seed=5, num_envs=20)
    assert task == "shoot" and ev.successes >= 15
    with pytest.raises(OptionError, match="shoot and pass"):
        sim.run("explore", episodes=1, steps=5, policy="oracle")


def test_mixed_policy_plays_script_and_random_segments():
    from cvatool.sim.agents import MixedPolicy, scripted_policy

    rng = np.random.default_rng(0)
    pol = MixedPolicy(64, 2, 8, rng)
    obs = np.full((64, 12), np.nan)
    obs[:, 0] = np.linspace(0, 256, 64)
    acts = np.stack([pol(obs) for _ in range(40)])
    script = scripted_policy(obs)
    same = (acts == script[None]).mean()
    assert 0.5 < same < 0.75  # half the segments scripted, a random action matches 1/7
    log = sim.run("shoot", episodes=2, seed=0, policy="mixed")
    assert log.metadata["cvatool.sim.policy"] == "mixed" and len(log.table) > 10

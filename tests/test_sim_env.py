"""The environments' contract: shapes, actions, autoreset, determinism, task rewards."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from cvatool.errors import OptionError
from cvatool.sim import InvalidActionError, Settings, SoccerEnv, VecSoccerEnv


def test_single_env_shape_and_actions():
    env = SoccerEnv(task="explore", opponent="stationary")
    assert env.action_space.n == 7
    obs, info = env.reset(seed=0)
    assert obs.shape == (16,) and obs.dtype == np.float64
    assert env.feature_names[:2] == ["y.ball.xc", "y.ball.yc"]
    assert env.feature_names[-4:] == ["y.agent.m1x", "y.agent.m1y", "y.agent.m2x", "y.agent.m2y"]
    for a in range(7):
        obs, reward, terminated, truncated, info = env.step(a)
        assert obs.shape == (16,) and reward == 0.0 and not terminated and not truncated
    env.step((-1, 1))
    with pytest.raises(InvalidActionError, match="does not exist"):
        env.step((0, 1))
    with pytest.raises(InvalidActionError):
        env.step(7)


def test_no_opponent_means_no_agent_features():
    env = SoccerEnv(task="shoot")
    obs, _ = env.reset(seed=1)
    assert obs.shape == (12,)
    assert all(not n.startswith("y.agent") for n in env.feature_names)


def test_bad_task_and_opponent():
    with pytest.raises(OptionError, match="unknown task"):
        VecSoccerEnv(2, task="dribble")
    with pytest.raises(OptionError, match="unknown opponent"):
        VecSoccerEnv(2, opponent="sleepy")


def test_single_env_truncates_and_needs_reset():
    env = SoccerEnv(task="explore", opponent="none", max_steps=5)
    env.reset(seed=0)
    flags = [env.step(3)[3] for _ in range(5)]
    assert flags == [False] * 4 + [True]
    with pytest.raises(RuntimeError, match="reset"):
        env.step(0)


def run_vec(seed, steps=60, **kw):
    env = VecSoccerEnv(8, seed=seed, **kw)
    obs, _ = env.reset()
    rng = np.random.default_rng(123)
    out: list[Any] = [obs]
    for _ in range(steps):
        obs, r, te, tr, info = env.step(rng.integers(0, 7, 8))
        out += [obs, r, te, tr, info["final_obs"]]
    return out


def test_determinism_same_seed_same_everything():
    a = run_vec(5, task="pass")
    b = run_vec(5, task="pass")
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    c = run_vec(6, task="pass")
    assert not np.array_equal(np.nan_to_num(a[-1]), np.nan_to_num(c[-1]))


def test_vec_autoreset_contract():
    env = VecSoccerEnv(3, task="explore", opponent="none", seed=0, max_steps=4)
    obs, _ = env.reset()
    for k in range(1, 9):
        before = env.world.rx[:, 0].copy()
        obs, r, te, tr, info = env.step(np.zeros(3, dtype=int))
        assert not te.any()
        if k % 4:
            assert not tr.any()
            np.testing.assert_array_equal(info["final_obs"], obs)
            assert (env.episode_step == k % 4).all()
        else:
            assert tr.all()
            # the world was reset: obs is the new episode's first, final_obs the last
            assert (env.episode_step == 0).all()
            assert not np.allclose(env.world.rx[:, 0], before + 0.03)
            assert not np.array_equal(np.nan_to_num(info["final_obs"]), np.nan_to_num(obs))


def test_shoot_goal_rewards_one_and_terminates():
    env = VecSoccerEnv(2, task="shoot", seed=0)
    env.reset()
    w = env.world
    # ball rolling into the goal in env 0, away from it in env 1
    w.bx[:] = 1.8
    w.by[:] = 0.0
    w.bvx[:] = [0.8, -0.5]
    w.bvy[:] = 0.0
    w.rx[:, 0] = -1.0
    for _ in range(5):
        obs, r, te, tr, info = env.step(np.full(2, 3))
        if te[0]:
            break
    assert te.tolist() == [True, False] and r.tolist() == [1.0, 0.0]
    assert info["goal"].tolist() == [True, False]
    assert env.episode_step[0] == 0  # reset in the same step


def test_shoot_start_geometry():
    env = VecSoccerEnv(2000, task="shoot", seed=3)
    env.reset()
    w = env.world
    d = np.hypot(2.0 - w.rx[:, 0], w.ry[:, 0])
    assert d.min() >= 1.4 and d.max() <= 2.0
    assert np.abs(w.ry[:, 0]).max() <= 1.3 - 0.25
    facing = np.arctan2(-w.ry[:, 0], 2.0 - w.rx[:, 0])
    err = np.remainder(w.th[:, 0] - facing + math.pi, 2 * math.pi) - math.pi
    assert np.abs(err).max() <= math.radians(20) + 1e-9
    # within 25 degrees of the goal's axis, seen from the goal
    assert np.abs(np.arctan2(w.ry[:, 0], 2.0 - w.rx[:, 0])).max() <= math.radians(25) + 1e-9
    # the ball's line passes 0.3-0.6 m beside the learner's start
    px, py = w.rx[:, 0] - w.bx, w.ry[:, 0] - w.by
    sp = np.hypot(w.bvx, w.bvy)
    cross = np.abs(px * w.bvy - py * w.bvx) / sp
    assert cross.min() >= 0.3 - 1e-9 and cross.max() <= 0.6 + 1e-9
    assert (w.bx == 1.7).all()
    # its speed stops it 0.3-0.8 m past the point beside the learner
    along = (px * w.bvx + py * w.bvy) / sp
    reach = sp**2 / (2 * 0.1)
    assert (reach - along).min() >= 0.3 - 1e-9 and (reach - along).max() <= 0.8 + 1e-9


def put(env, learner, partner, ball, ball_v=(0.0, 0.0)):
    w = env.world
    w.rx[0], w.ry[0], w.th[0] = (
        [learner[0], partner[0]],
        [learner[1], partner[1]],
        [learner[2], partner[2]],
    )
    w.rc[0], w.rs[0] = np.cos(w.th[0]), np.sin(w.th[0])
    w.bx[0], w.by[0] = ball
    w.bvx[0], w.bvy[0] = ball_v


def test_pass_hit_rewards_one():
    env = VecSoccerEnv(1, task="pass", opponent="stationary", seed=0)
    env.reset()
    # learner at -0.5 drives at the ball at 0.0 towards the partner at 0.8
    put(env, (-0.5, 0.0, 0.0), (0.8, 0.0, 0.0), (-0.2, 0.0))
    rewards = []
    for _ in range(60):
        obs, r, te, tr, info = env.step([0])
        rewards.append(r[0])
        if te[0]:
            break
    assert te[0] and rewards[-1] == 1.0 and sum(rewards[:-1]) == 0


def test_pass_ball_from_partner_alone_is_no_hit():
    env = VecSoccerEnv(1, task="pass", opponent="stationary", seed=0)
    env.reset()
    put(env, (-1.5, 1.0, 0.0), (0.8, 0.0, 0.0), (0.3, 0.0), (0.5, 0.0))
    for _ in range(20):
        obs, r, te, tr, info = env.step([3])
        assert not te[0]


def test_pass_collision_penalty():
    env = VecSoccerEnv(1, task="pass", opponent="stationary", seed=0)
    env.reset()
    put(env, (0.0, 0.0, 0.0), (0.5, 0.0, math.pi / 2), (-1.0, 1.0))
    for _ in range(20):
        obs, r, te, tr, info = env.step([0])
        if te[0]:
            break
    assert te[0] and r[0] == pytest.approx(-0.8) and info["collision"][0]


def test_explore_never_terminates_and_rolls_rarely():
    s = Settings()
    env = VecSoccerEnv(64, task="explore", opponent="none", settings=s, seed=2, max_steps=10**6)
    env.reset()
    rolls = 0
    for _ in range(200):
        still = np.hypot(env.world.bvx, env.world.bvy) == 0
        obs, r, te, tr, info = env.step(np.full(64, 3))
        rolls += int((still & (np.hypot(env.world.bvx, env.world.bvy) > 0)).sum())
        assert not te.any() and not tr.any() and not r.any()
    # expected 64 * 200 * dt / roll_interval rolls (128 at the defaults), Poisson
    expected = 64 * 200 * s.dt / s.explore.roll_interval
    assert 0.6 * expected < rolls < 1.5 * expected


@pytest.mark.parametrize(
    ("task", "opponent"),
    [
        ("explore", "random"),
        ("explore", "chaser"),
        ("pass", "chaser"),
        ("shoot", "none"),
        ("explore", "forward-right"),
    ],
)
def test_single_env_follows_the_batched_code(task, opponent):
    # SoccerEnv steps on Python floats; it must reproduce VecSoccerEnv(1) with the same seed
    single = SoccerEnv(task=task, opponent=opponent, max_steps=300)
    vec = VecSoccerEnv(1, task=task, opponent=opponent, seed=3, max_steps=300)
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


def test_single_env_world_edits_take_effect():
    env = SoccerEnv(task="shoot")
    env.reset(seed=0)
    w = env.world
    w.bx[0], w.by[0], w.bvx[0], w.bvy[0] = 1.8, 0.0, 0.8, 0.0
    w.rx[0, 0], w.ry[0, 0] = -1.0, 0.0
    for _ in range(5):
        obs, r, te, tr, info = env.step(3)
        if te:
            break
    assert te and r == 1.0 and info["goal"]


def test_shoot_pass_mark():
    # random < 10 %, the drive-at-the-ball script 20-70 % (room to learn and to beat it)
    from cvatool.sim.sample_data import shoot_success

    assert shoot_success("random", episodes=600, seed=0) < 0.10
    assert 0.20 <= shoot_success("scripted", episodes=600, seed=0) <= 0.70


def test_single_env_follows_the_batched_code_with_lag_and_slip():
    s = Settings().with_overrides(["robot.lag=0.1", "robot.slip_speed=0.2", "robot.slip_yaw=0.1"])
    single = SoccerEnv(task="explore", opponent="random", settings=s, max_steps=200)
    vec = VecSoccerEnv(1, task="explore", opponent="random", settings=s, seed=4, max_steps=200)
    o1, _ = single.reset(seed=4)
    o2, _ = vec.reset()
    np.testing.assert_array_equal(o1, o2[0])
    rng = np.random.default_rng(0)
    for _ in range(200):
        a = int(rng.integers(7))
        o1, r1, te1, tr1, _ = single.step(a)
        o2, r2, te2, tr2, info = vec.step([a])
        np.testing.assert_allclose(o1, info["final_obs"][0], rtol=0, atol=1e-9)
        if te1 or tr1:
            break

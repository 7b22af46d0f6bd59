"""Online and offline learning reach the optimal Q of small MDPs (value iteration in the tests)."""

from __future__ import annotations

import numpy as np
import pytest
from test_rl_mdp import (
    FEATURES,
    TabularVecEnv,
    hold_value_iteration,
    q_by_label,
    random_mdp,
    rollout_log,
    value_iteration,
)

from cvatool.rl.macro import macro_transitions
from cvatool.rl.offline import OfflineQ
from cvatool.rl.online import OnlineQLearning
from cvatool.rl.qlearning import QTable
from cvatool.rl.states import DiscreteEncoder

GAMMA = 0.9


def _offline(log: dict[str, np.ndarray], n_actions: int, max_hold: int = 50) -> QTable:
    enc = DiscreteEncoder(FEATURES)
    codes = enc.encode_log(np.zeros((len(log["s"]), 0)), log["s"][:, None], log["episode"])
    from cvatool.rl.quantize import StateIndex

    index = StateIndex(1)
    ids = index.lookup(codes)
    tr = macro_transitions(
        ids,
        log["a"],
        log["reward"],
        log["episode"],
        log["done"],
        gamma=GAMMA,
        max_hold=max_hold,
        truncated=log["trunc"],
    )
    return OfflineQ(n_actions, tol=1e-10).fit(tr, len(index)).to_table(index)


@pytest.mark.parametrize("trace_lambda", [0.0, 0.8])  # 0.8: Watkins's Q(lambda), rl/traces.py
def test_online_learning_reaches_value_iteration_on_a_deterministic_mdp(
    trace_lambda: float,
) -> None:
    rng = np.random.default_rng(0)
    p, r, terminal = random_mdp(6, 3, rng, deterministic=True)
    q_star = value_iteration(p, r, terminal, GAMMA)
    env = TabularVecEnv(p, r, terminal, num_envs=16, seed=1, time_limit=30)
    # deterministic transitions: a constant rate converges geometrically
    learner = OnlineQLearning(
        DiscreteEncoder(FEATURES),
        episodes=3000,
        gamma=GAMMA,
        n_actions=3,
        alpha=0.5,
        epsilon_end=0.5,
        seed=2,
        trace_lambda=trace_lambda,
    ).fit(env)
    q = q_by_label(learner.table_, 6, 3)
    np.testing.assert_allclose(q[:5], q_star[:5], atol=1e-6)


def test_online_learning_reaches_value_iteration_on_a_stochastic_mdp() -> None:
    rng = np.random.default_rng(5)
    p, r, terminal = random_mdp(5, 2, rng)
    q_star = value_iteration(p, r, terminal, GAMMA)
    env = TabularVecEnv(p, r, terminal, num_envs=64, seed=6, time_limit=40)
    learner = OnlineQLearning(
        DiscreteEncoder(FEATURES), episodes=6000, gamma=GAMMA, n_actions=2, epsilon_end=0.5, seed=7
    ).fit(env)
    q = q_by_label(learner.table_, 5, 2)
    np.testing.assert_allclose(q[:4], q_star[:4], atol=0.1)
    assert np.array_equal(q[:4].argmax(axis=1), q_star[:4].argmax(axis=1))


def test_online_held_actions_reach_the_semi_mdp_optimum() -> None:
    rng = np.random.default_rng(8)
    p, r, terminal = random_mdp(4, 2, rng, self_loops=True, deterministic=False)
    q_star = hold_value_iteration(p, r, terminal, GAMMA, max_hold=3)
    env = TabularVecEnv(p, r, terminal, num_envs=64, seed=9, time_limit=40)
    learner = OnlineQLearning(
        DiscreteEncoder(FEATURES),
        episodes=6000,
        gamma=GAMMA,
        n_actions=2,
        epsilon_end=0.5,
        max_hold=3,
        seed=10,
    ).fit(env)
    q = q_by_label(learner.table_, 4, 2)
    np.testing.assert_allclose(q[:3], q_star[:3], atol=0.1)


def test_offline_learning_reaches_value_iteration_on_a_deterministic_mdp() -> None:
    rng = np.random.default_rng(11)
    p, r, terminal = random_mdp(6, 3, rng, deterministic=True)
    q_star = value_iteration(p, r, terminal, GAMMA)
    log = rollout_log(p, r, terminal, 400, rng)
    q = q_by_label(_offline(log, 3), 6, 3)
    np.testing.assert_allclose(q[:5], q_star[:5], atol=1e-8)


def test_offline_learning_of_held_actions_reaches_the_semi_mdp_optimum() -> None:
    # logged actions held 100 ticks, so that every hold ends by a state change or the cap
    rng = np.random.default_rng(12)
    p, r, terminal = random_mdp(4, 2, rng, self_loops=True)
    q_star = hold_value_iteration(p, r, terminal, GAMMA, max_hold=3)
    log = rollout_log(p, r, terminal, 6000, rng, time_limit=100, hold=100)
    q = q_by_label(_offline(log, 2, max_hold=3), 4, 2)
    np.testing.assert_allclose(q[:3], q_star[:3], atol=0.06)


def test_offline_result_does_not_depend_on_episode_order() -> None:
    rng = np.random.default_rng(13)
    p, r, terminal = random_mdp(6, 3, rng)
    log = rollout_log(p, r, terminal, 300, rng)
    episodes = np.unique(log["episode"])
    order = rng.permutation(episodes)
    rows = np.concatenate([np.flatnonzero(log["episode"] == e) for e in order])
    shuffled = {k: v[rows] for k, v in log.items()}
    a = q_by_label(_offline(log, 3), 6, 3)
    b = q_by_label(_offline(shuffled, 3), 6, 3)
    np.testing.assert_allclose(a, b, atol=1e-9, equal_nan=True)


def test_offline_max_ignores_actions_never_seen() -> None:
    # state 0 -> action 0 -> state 1 (reward 0); in state 1 only action 1 was seen, worth -1
    log = {
        "s": np.array([0, 1]),
        "a": np.array([0, 1]),
        "reward": np.array([0.0, -1.0]),
        "done": np.array([False, True]),
        "episode": np.array([0, 0]),
        "trunc": np.array([False, False]),
    }
    q = q_by_label(_offline(log, 3), 2, 3)
    assert q[1, 1] == -1.0
    assert q[0, 0] == GAMMA * -1.0  # not gamma * 0 from the unseen actions of state 1


def test_online_refit_reaches_the_semi_mdp_optimum_of_its_experience() -> None:
    rng = np.random.default_rng(14)
    p, r, terminal = random_mdp(4, 2, rng, self_loops=True)
    q_star = hold_value_iteration(p, r, terminal, GAMMA, max_hold=3)
    env = TabularVecEnv(p, r, terminal, num_envs=64, seed=15, time_limit=40)
    learner = OnlineQLearning(
        DiscreteEncoder(FEATURES),
        episodes=6000,
        gamma=GAMMA,
        n_actions=2,
        epsilon_end=0.5,
        max_hold=3,
        refit=True,
        seed=16,
    ).fit(env)
    q = q_by_label(learner.table_, 4, 2)
    np.testing.assert_allclose(q[:3], q_star[:3], atol=0.05)
    assert learner.refit_.converged_

"""Watkins's Q(lambda) over holds and planning during online learning, against hand computations."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from test_rl_mdp import FEATURES, TabularVecEnv, q_by_label, random_mdp, value_iteration

from cvatool.errors import OptionError
from cvatool.rl.config import LearnConfig
from cvatool.rl.macro import MacroTransitions
from cvatool.rl.online import OnlineQLearning
from cvatool.rl.qlearning import QLearner
from cvatool.rl.states import DiscreteEncoder
from cvatool.rl.traces import WatkinsTraces

GAMMA = 0.9


def _learner(n_states: int, n_actions: int = 2, alpha: float | None = 1.0) -> QLearner:
    learner = QLearner(n_actions, gamma=GAMMA, alpha=alpha).start(1)
    learner.table_.state_ids(np.arange(n_states)[:, None])  # ids 0..n-1 are the labels
    return learner


def _hold(s, a, r, k, s2, term):  # type: ignore[no-untyped-def]
    """One hold per environment: arrays of length B (one entry each)."""
    return MacroTransitions(
        np.atleast_1d(np.asarray(s, dtype=np.int64)),
        np.atleast_1d(np.asarray(a, dtype=np.int64)),
        np.atleast_1d(np.asarray(r, dtype=float)),
        np.atleast_1d(GAMMA ** np.asarray(k, dtype=float)),
        np.atleast_1d(np.asarray(s2, dtype=np.int64)),
        np.atleast_1d(np.asarray(term, dtype=bool)),
        np.atleast_1d(np.asarray(k, dtype=np.int64)),
    )


@pytest.mark.parametrize("lam", [0.0, 0.5, 1.0])
def test_one_episode_of_a_chain_spreads_the_reward_by_gamma_k_lambda(lam: float) -> None:
    # a chain 0 -> 1 -> ... -> 4 -> end with reward 1 at the end, holds of k_i ticks, alpha 1:
    # every delta is 0 but the last (1), which reaches hold j with the weight
    # prod_{j <= i < 4} gamma^k_i lambda: it comes sum_{j <= i < 4} k_i ticks after
    # hold j began (Sutton & Barto 2018, section 12.10)
    ticks = [1, 2, 3, 1, 2]
    learner = _learner(5)
    traces = WatkinsTraces(1, lam)
    for s, k in enumerate(ticks):
        last = s == len(ticks) - 1
        traces.update(learner, np.array([0]), _hold(s, 0, float(last), k, min(s + 1, 4), last))
    q = learner.table_.q[:5, 0]
    expected = np.ones(5)
    for j in range(4):
        expected[j] = np.prod([GAMMA ** ticks[i] * lam for i in range(j, 4)])
    # the reward comes at the last hold's first tick, undiscounted in r^(k)
    np.testing.assert_allclose(q, expected, rtol=0, atol=1e-12)
    if lam == 1.0:  # lambda = 1 and alpha = 1: the return of each hold, Q* of the chain
        np.testing.assert_allclose(q[:4], [GAMMA ** sum(ticks[j:4]) for j in range(4)])


def test_a_cut_trace_keeps_the_delta_from_the_holds_before_it() -> None:
    learner = _learner(3)
    traces = WatkinsTraces(1, 1.0)
    env = np.array([0])
    traces.update(learner, env, _hold(0, 0, 0.0, 1, 1, False))
    traces.cut(env)  # an exploratory action: Watkins's rule
    traces.update(learner, env, _hold(1, 1, 1.0, 1, 2, True))
    q = learner.table_.q
    assert q[1, 1] == 1.0 and q[0, 0] == 0.0


def test_a_revisited_state_action_restarts_its_trace_at_one() -> None:
    # replacing traces (Singh & Sutton 1996): 0 -> 0 (self loop) -> end, lambda 1, alpha 1
    learner = _learner(2)
    traces = WatkinsTraces(1, 1.0)
    env = np.array([0])
    traces.update(learner, env, _hold(0, 0, 0.0, 1, 0, False))
    traces.update(learner, env, _hold(0, 0, 1.0, 1, 1, True))
    # accumulating traces would give 1 + gamma (weights 1 and gamma on the same entry)
    assert learner.table_.q[0, 0] == pytest.approx(1.0, abs=1e-12)
    assert learner.table_.visits[0, 0] == 2


def test_environments_of_one_tick_move_a_shared_entry_by_their_mean() -> None:
    learner = _learner(3, alpha=0.5)
    traces = WatkinsTraces(2, 0.0)
    both = MacroTransitions(
        np.array([0, 0]),
        np.array([1, 1]),
        np.array([1.0, 0.0]),
        np.array([GAMMA, GAMMA]),
        np.array([1, 2]),
        np.array([True, True]),
        np.array([1, 1]),
    )
    traces.update(learner, np.array([0, 1]), both)
    assert learner.table_.q[0, 1] == pytest.approx(0.5 * (1.0 + 0.0) / 2)
    assert learner.table_.visits[0, 1] == 2


def test_the_decaying_rate_of_a_traced_entry_is_its_own() -> None:
    learner = _learner(2, alpha=None)  # visits^-0.8, floored at 0.01
    traces = WatkinsTraces(1, 1.0)
    env = np.array([0])
    for _ in range(3):  # three visits of (0, 0) before the traced step
        traces.update(learner, env, _hold(0, 0, 0.0, 1, 0, False))
    traces.update(learner, env, _hold(0, 1, 1.0, 1, 1, True))
    # (0, 1): first visit, rate 1, delta 1; (0, 0): weight gamma (lambda 1), rate 3^-0.8
    assert learner.table_.q[0, 1] == pytest.approx(1.0)
    assert learner.table_.q[0, 0] == pytest.approx(3**-0.8 * GAMMA)


@pytest.mark.parametrize("planning", [{"plan_every": 50}, {"sweep_budget": 50}])
def test_planning_during_learning_gives_the_behaviour_the_fixed_point(
    planning: dict[str, int],
) -> None:
    # a deterministic MDP and a tiny constant rate: 200 episodes of Q-learning
    # leave Q far from Q*; planning every 50 episodes, or prioritized sweeping
    # after every tick (50 backups), puts the fixed point of the experience
    # (Q* on every seen state-action) into the table
    rng = np.random.default_rng(3)
    p, r, terminal = random_mdp(6, 3, rng, deterministic=True)
    q_star = value_iteration(p, r, terminal, GAMMA)

    def run(**kw: Any) -> np.ndarray:
        env = TabularVecEnv(p, r, terminal, num_envs=8, seed=4, time_limit=30)
        learner = OnlineQLearning(
            DiscreteEncoder(FEATURES),
            episodes=200,
            gamma=GAMMA,
            n_actions=3,
            alpha=0.001,
            epsilon_end=1.0,
            epsilon_start=1.0,
            seed=5,
            **kw,
        ).fit(env)
        return q_by_label(learner.table_, 6, 3)[:5]

    planned, plain = run(**planning), run()
    assert np.abs(plain - q_star[:5]).max() > 0.1
    # after the last plan (at 150 episodes) 50 more episodes of steps of 0.001
    np.testing.assert_allclose(planned, q_star[:5], atol=0.01)


@pytest.mark.parametrize(
    ("field", "value"), [("trace_lambda", 1.5), ("trace_lambda", float("nan")), ("plan_every", -1)]
)
def test_bad_trace_and_planning_settings_name_their_field(field: str, value: float) -> None:
    kwargs: dict[str, Any] = {field: value}
    with pytest.raises(OptionError) as err:
        LearnConfig(**kwargs)
    assert err.value.name == field

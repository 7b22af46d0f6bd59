"""n-step macro targets (cvatool.rl.macro.n_step) against hand-computed values."""

import numpy as np
import pytest

from cvatool.errors import OptionError
from cvatool.rl.macro import MacroTransitions, macro_transitions, n_step
from cvatool.rl.offline import OfflineQ

G = 0.9


def chain():
    # one episode: s0 -(a0, 2 ticks, r 0)-> s1 -(a1, 3 ticks, r 0.5)-> s2 -(a2, 1 tick, r 1)-> end
    return MacroTransitions(
        state=np.array([0, 1, 2]),
        action=np.array([0, 1, 2]),
        reward=np.array([0.0, 0.5, 1.0]),
        discount=np.array([G**2, G**3, G]),
        next_state=np.array([1, 2, 2]),
        terminated=np.array([False, False, True]),
        ticks=np.array([2, 3, 1]),
        following=np.array([1, 2, -1]),
    )


def test_n_step_targets_by_hand():
    two = n_step(chain(), 2)
    np.testing.assert_allclose(two.reward, [0 + G**2 * 0.5, 0.5 + G**3 * 1.0, 1.0])
    np.testing.assert_allclose(two.discount, [G**5, G**4, G])
    assert two.next_state.tolist() == [2, 2, 2]
    assert two.terminated.tolist() == [False, True, True]
    assert two.ticks.tolist() == [5, 4, 1]
    three = n_step(chain(), 3)
    assert three.reward[0] == pytest.approx(G**2 * 0.5 + G**5 * 1.0)
    assert three.terminated[0] and three.ticks[0] == 6
    # beyond the episode's end nothing changes
    np.testing.assert_allclose(n_step(chain(), 10).reward, three.reward)
    assert n_step(chain(), 1) is not None
    with pytest.raises(OptionError):
        n_step(chain(), 0)


def test_deterministic_chain_has_the_same_fixed_point_at_every_n():
    q1 = OfflineQ(3, tol=1e-12).fit(chain(), 3).q_
    q3 = OfflineQ(3, tol=1e-12).fit(n_step(chain(), 3), 3).q_
    np.testing.assert_allclose(q1, q3, atol=1e-10)
    # by hand: Q(s2, a2) = 1; Q(s1, a1) = 0.5 + G^3; Q(s0, a0) = G^2 (0.5 + G^3)
    assert q1[0, 0] == pytest.approx(G**2 * (0.5 + G**3))


def test_log_holds_are_linked_within_episodes():
    # episode 0: action 0 for 2 rows, action 1 for 2 rows (done); episode 1: 3 rows truncated
    states = np.array([0, 0, 1, 1, 2, 2, 2])
    actions = np.array([0, 0, 1, 1, 3, 3, 3])
    rewards = np.array([0, 0, 0, 1.0, 0, 0, 0])
    episode = np.array([0, 0, 0, 0, 1, 1, 1])
    done = np.array([0, 0, 0, 1, 0, 0, 1], dtype=bool)
    trunc = np.array([0, 0, 0, 0, 0, 0, 1], dtype=bool)
    tr = macro_transitions(states, actions, rewards, episode, done, gamma=G, truncated=trunc)
    assert len(tr) == 2 and tr.dropped_tails == 1
    assert tr.following is not None and tr.following.tolist() == [1, -1]
    two = n_step(tr, 2)
    assert two.reward[0] == pytest.approx(G**2 * G * 1.0) and two.terminated[0]


def test_prior_visits_shrink_a_lucky_rare_action():
    # one state: action 0 tried once (reward 1), action 1 ten times (reward 0.5); both end
    tr = MacroTransitions(
        state=np.zeros(11, dtype=np.int64),
        action=np.array([0] + [1] * 10),
        reward=np.array([1.0] + [0.5] * 10),
        discount=np.full(11, G),
        next_state=np.zeros(11, dtype=np.int64),
        terminated=np.ones(11, dtype=bool),
        ticks=np.ones(11, dtype=np.int64),
    )
    plain = OfflineQ(2).fit(tr, 1).q_[0]
    np.testing.assert_allclose(plain, [1.0, 0.5])
    # by hand: 1 / (1 + 3) = 0.25 against 5 / (10 + 3) = 0.385: the tried action wins
    shrunk = OfflineQ(2, prior_visits=3.0).fit(tr, 1).q_[0]
    np.testing.assert_allclose(shrunk, [0.25, 5 / 13])

"""Prioritized sweeping over holds, against hand computations and the offline fixed point.

In the online learner it is tested beside planning (test_rl_traces.py).
"""

from __future__ import annotations

import numpy as np
import pytest

from cvatool.errors import OptionError
from cvatool.rl.config import LearnConfig
from cvatool.rl.macro import MacroTransitions
from cvatool.rl.offline import OfflineQ
from cvatool.rl.qlearning import QTable
from cvatool.rl.quantize import StateIndex
from cvatool.rl.sweeping import PrioritizedSweeping

GAMMA = 0.9


def _table(n_states: int, n_actions: int) -> QTable:
    table = QTable(StateIndex(1), n_actions)
    table.state_ids(np.arange(n_states)[:, None])  # ids 0..n-1 are the labels
    return table


def _holds(rows: list[tuple[int, int, float, int, int, bool]]) -> MacroTransitions:
    """(s, a, r, k, s', terminated) rows as macro transitions, discount gamma^k."""
    s, a, r, k, s2, end = (np.array(c) for c in zip(*rows, strict=True))
    return MacroTransitions(
        s.astype(np.int64),
        a.astype(np.int64),
        r.astype(float),
        GAMMA ** k.astype(float),
        s2.astype(np.int64),
        end.astype(bool),
        k.astype(np.int64),
    )


def test_a_chain_is_swept_from_the_reward_backwards_by_hand() -> None:
    # 0 -(a0, 2 ticks)-> 1 -(a0, 1 tick)-> end with reward 1.  The hold into the
    # end is the only one whose backup differs from Q (1 against 0); its change
    # of V(1) queues the predecessor (0, 0) with priority gamma^2 * 1.
    table = _table(2, 2)
    ps = PrioritizedSweeping(budget=1)
    ps.observe(table, _holds([(0, 0, 0.0, 2, 1, False), (1, 0, 1.0, 1, 1, True)]))
    assert ps.priority == {(1, 0): 1.0}
    assert ps.sweep(table) == 1
    assert table.q[1, 0] == 1.0 and table.q[0, 0] == 0.0
    assert ps.priority == {(0, 0): pytest.approx(GAMMA**2)}
    assert ps.sweep(table) == 1
    assert table.q[0, 0] == pytest.approx(GAMMA**2)
    assert ps.sweep(table) == 0 and ps.backups_ == 2  # nothing left to do


def test_the_model_averages_the_holds_of_a_state_action_by_hand() -> None:
    # (0, 1) taken 4 times: twice to the end with reward 1, twice (3 ticks) to
    # state 1, whose only action ends with reward 0.5: Q(0, 1) = (2 + 2 g^3 0.5) / 4
    table = _table(2, 2)
    ps = PrioritizedSweeping(budget=100)
    rows = [(0, 1, 1.0, 1, 0, True)] * 2 + [(0, 1, 0.0, 3, 1, False)] * 2
    ps.observe(table, _holds([*rows, (1, 0, 0.5, 1, 1, True)]))
    ps.sweep(table)
    assert table.q[1, 0] == pytest.approx(0.5)
    assert table.q[0, 1] == pytest.approx((2.0 + 2 * GAMMA**3 * 0.5) / 4)
    assert table.q[0, 0] == 0.0  # never taken: never backed up


def test_an_unlimited_budget_reaches_the_offline_fixed_point() -> None:
    # random holds of a random MDP, fed in batches: with budget enough to empty
    # the queue, Q on every seen state-action is the OfflineQ fixed point of
    # the same holds (the max over seen actions in both)
    rng = np.random.default_rng(7)
    n_s, n_a, n = 8, 3, 600
    s = rng.integers(0, n_s, n)
    a = rng.integers(0, n_a, n)
    end = rng.random(n) < 0.15
    rows = [
        (
            int(s[i]),
            int(a[i]),
            float(rng.random() < 0.3) if end[i] else 0.0,
            int(rng.integers(1, 4)),
            int(rng.integers(0, n_s)),
            bool(end[i]),
        )
        for i in range(n)
    ]
    table = _table(n_s, n_a)
    ps = PrioritizedSweeping(budget=10**7, theta=1e-13)
    for lo in range(0, n, 50):
        ps.observe(table, _holds(rows[lo : lo + 50]))
        ps.sweep(table, budget=7)  # a small budget between batches
    ps.sweep(table)
    assert not ps.priority
    tr = _holds(rows)
    off = OfflineQ(n_a, tol=1e-13).fit(tr, n_s)
    seen = off.visits_ > 0
    np.testing.assert_allclose(table.q[:n_s][seen], off.q_[seen], atol=1e-10)


@pytest.mark.parametrize("bad", [0, -1, True, 2.5])
def test_a_bad_budget_is_an_option_error(bad: object) -> None:
    with pytest.raises(OptionError) as err:
        PrioritizedSweeping(budget=bad)  # type: ignore[arg-type]
    assert err.value.name == "sweep_budget"
    if bad != 0:
        with pytest.raises(OptionError) as err:
            LearnConfig(sweep_budget=bad)  # type: ignore[arg-type]
        assert err.value.name == "sweep_budget"
    assert LearnConfig().sweep_budget == 0 and LearnConfig.paper().sweep_budget == 0

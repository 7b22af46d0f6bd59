"""Offline support constraint (discrete BCQ) and the policy's decision points, by hand.

The MDP of the support tests (gamma 0.9, every hold one tick):

- state 0: action 0 taken 14 times, reward 0.5, the episode ends;
  action 1 taken once, reward 1.0, the episode ends;
- state 1: action 0 taken 4 times, reward 0, to state 0;
  action 1 taken once, reward 0.6, the episode ends.

By hand, every seen action eligible: V(0) = 1, Q(1, 0) = 0.9, Q(1, 1) = 0.6,
greedy 0 -> 1, 1 -> 0.  With support 0.2 (discrete BCQ: n(s, a) / max n(s, .)
>= 0.2): in state 0 action 1 has 1/14 < 0.2 and is out, so V(0) = 0.5 and
Q(1, 0) = 0.45; in state 1 action 1 has 1/4 >= 0.2 and stays, so V(1) = 0.6
and the greedy actions become 0 -> 0, 1 -> 1.  With 0.5, 1/4 is out too:
1 -> 0 (V(1) = 0.45).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from cvatool.cli import app
from cvatool.errors import OptionError
from cvatool.rl import macro
from cvatool.rl.config import LearnConfig
from cvatool.rl.macro import MacroTransitions, macro_transitions
from cvatool.rl.offline import OfflineQ
from cvatool.rl.qtable import QTableFile, read_qtable

G = 0.9

# (state, action, reward, next state or -1 for the end), repeated
_HOLDS = [(0, 0, 0.5, -1)] * 14 + [(0, 1, 1.0, -1)] + [(1, 0, 0.0, 0)] * 4 + [(1, 1, 0.6, -1)]


def _transitions() -> MacroTransitions:
    s, a, r, s2 = (np.array(c) for c in zip(*_HOLDS, strict=True))
    return MacroTransitions(
        state=s.astype(np.int64),
        action=a.astype(np.int64),
        reward=r.astype(float),
        discount=np.full(s.size, G),
        next_state=np.maximum(s2, 0).astype(np.int64),
        terminated=s2 < 0,
        ticks=np.ones(s.size, dtype=np.int64),
    )


@pytest.mark.parametrize(
    ("tau", "q1", "greedy", "eligible"),
    [
        (0.0, [0.9, 0.6], [1, 0], 4),
        (0.2, [0.45, 0.6], [0, 1], 3),
        (0.25, [0.45, 0.6], [0, 1], 3),  # 1/4 is exactly the threshold: still eligible
        (0.5, [0.45, 0.6], [0, 0], 2),
        (1.0, [0.45, 0.6], [0, 0], 2),
    ],
)
def test_support_restricts_the_max_and_the_policy_by_hand(
    tau: float, q1: list[float], greedy: list[int], eligible: int
) -> None:
    off = OfflineQ(2, tol=1e-12, support=tau).fit(_transitions(), 2)
    np.testing.assert_allclose(off.q_[1], q1, atol=1e-9)
    np.testing.assert_allclose(off.q_[0], [0.5, 1.0], atol=1e-9)  # the terminal means
    assert off.coverage_.state_actions == 4
    assert off.coverage_.eligible_state_actions == eligible == int(off.eligible_.sum())
    from cvatool.rl.quantize import StateIndex

    index = StateIndex(1)
    index.lookup(np.array([[0], [1]], dtype=np.int32))
    table = off.to_table(index)
    assert table.greedy(np.array([0, 1])).tolist() == greedy
    # the visits of the ineligible actions are gone from the table, the others kept
    assert table.visits[0].tolist() == ([14, 1] if tau * 14 <= 1 else [14, 0])
    assert table.visits[1, 0] == 4


def test_support_is_checked() -> None:
    with pytest.raises(ValueError, match="support"):
        OfflineQ(2, support=1.5)
    with pytest.raises(OptionError) as info:
        LearnConfig(support=-0.1)
    assert info.value.name == "support"
    assert LearnConfig.paper().support_for("shoot") == 0.0
    # the library's per-task defaults (round 5), an explicit value over them, a mapping accepted
    assert (LearnConfig().support_for("shoot"), LearnConfig().support_for("pass")) == (0.5, 0.1)
    assert LearnConfig(support=0.0).support_for("shoot") == 0.0
    assert LearnConfig(default_support={"pass": 0.3}).support_for("pass") == 0.3  # type: ignore[arg-type]
    assert LearnConfig().support_for(None) == 0.0  # a discrete log: no task, no support
    with pytest.raises(OptionError):
        LearnConfig(default_support={"shoot": 2.0})  # type: ignore[arg-type]


def _discrete_log(path: Path) -> Path:
    rows = []
    for e, (s, a, r, s2) in enumerate(_HOLDS):
        rows.append((e, float(a), float(s), r, s2 < 0))
        if s2 >= 0:  # then the state-0 hold the episode ends with: action 0, reward 0.5
            rows.append((e, 0.0, float(s2), 0.5, True))
    pd.DataFrame(rows, columns=["episode", "u.a", "y.grid.s", "reward", "done"]).to_parquet(path)
    return path


def test_support_flag_reaches_the_file_and_round_trips(tmp_path: Path) -> None:
    log = _discrete_log(tmp_path / "mdp.parquet")
    out = tmp_path / "q.parquet"
    args = ["learn", "--offline", str(log), "--state", "discrete", "--gamma", "0.9"]
    res = CliRunner().invoke(app, [*args, "--tol", "1e-12", "--support", "0.2", "-o", str(out)])
    assert res.exit_code == 0, res.output
    assert "3 of 4 state-actions eligible" in res.output
    qf = read_qtable(out)
    assert qf.metadata["config"]["support"] == 0.2
    assert qf.metadata["coverage"]["eligible_state_actions"] == 3
    assert qf.metadata["min_hold"] == 1  # the discrete log's default decision rule
    assert qf.metadata["support"] == 0.2
    sid = {int(lab): i for i, lab in enumerate(qf.table.index.rows()[:, 0])}
    # state 0 got 4 more holds of action 0 (the ends of the state-1 episodes): 18 against 1
    assert qf.table.visits[sid[0]].tolist()[:2] == [18, 0]
    np.testing.assert_allclose(qf.table.q[sid[1], :2], [0.45, 0.6], atol=1e-9)
    assert qf.table.greedy(np.array([sid[0], sid[1]])).tolist() == [0, 1]
    bad = CliRunner().invoke(app, [*args, "--support", "2", "-o", str(tmp_path / "b.parquet")])
    assert bad.exit_code == 2 and not (tmp_path / "b.parquet").exists()


# --- the policy's decision points (macro_transitions min_hold / interrupted) ---

_S = [0, 1, 0, 2, 2, 2, 3]
_A = [0, 0, 0, 0, 1, 1, 1]
_R = [0.0, 0, 0, 0, 0, 0, 1]
_EP = [0] * 7
_DONE = [False] * 6 + [True]


def test_decision_points_with_a_minimum_hold_by_hand() -> None:
    # min_hold 1: a hold ends at every state or action change (5 of them) and the end
    one = macro_transitions(_S, _A, _R, _EP, _DONE, gamma=G)
    assert one.state.tolist() == [0, 1, 0, 2, 2, 3]
    # min_hold 3: rows 0-2 (state 0, ends in 2 at row 3), row 3 (action 0 changed after
    # 1 tick: interrupted, ends in its own state 2), rows 4-6 (the change to 3 at 2 ticks
    # does not count, the episode ends with reward 1 at its 3rd tick)
    three = macro_transitions(_S, _A, _R, _EP, _DONE, gamma=G, min_hold=3)
    assert three.state.tolist() == [0, 2, 2]
    assert three.action.tolist() == [0, 0, 1]
    assert three.ticks.tolist() == [3, 1, 3]
    assert three.next_state[:2].tolist() == [2, 2]
    assert three.terminated.tolist() == [False, False, True]
    np.testing.assert_allclose(three.reward, [0.0, 0.0, G**2])
    np.testing.assert_allclose(three.discount, [G**3, G, G**3])
    assert three.following is not None and three.following.tolist() == [1, 2, -1]
    # drop: the interrupted hold is left out, and the hold before it loses its link
    drop = macro_transitions(_S, _A, _R, _EP, _DONE, gamma=G, min_hold=3, interrupted="drop")
    assert drop.state.tolist() == [0, 2] and drop.action.tolist() == [0, 1]
    assert drop.dropped_tails == 1
    assert drop.following is not None and drop.following.tolist() == [-1, -1]


def test_a_return_to_the_start_state_does_not_end_a_hold() -> None:
    s, a = [0, 1, 0, 0, 1], [0] * 5
    r, ep, done = [0.0] * 5, [0] * 5, [False] * 4 + [True]
    assert len(macro_transitions(s, a, r, ep, done, gamma=G)) == 4
    two = macro_transitions(s, a, r, ep, done, gamma=G, min_hold=2)
    # the policy compares with the state its hold began in: 0 -> 1 -> 0 -> 0 is one hold
    assert two.state.tolist() == [0, 1] and two.ticks.tolist() == [4, 1]
    assert two.next_state[0] == 1


def test_the_one_pass_cut_equals_the_vectorised_one_at_min_hold_1() -> None:
    rng = np.random.default_rng(3)
    n = 2000
    s = rng.integers(0, 3, n)
    a = rng.integers(0, 2, n)
    ep = np.cumsum(rng.random(n) < 0.02).astype(np.int64)
    done = np.r_[ep[1:] != ep[:-1], True] & (rng.random(n) < 0.7)
    for max_hold in (1, 3, 50):
        starts, cut = macro._decision_points(s, a, ep, done, 1, max_hold)
        assert np.array_equal(starts, macro._change_points(s, a, ep, done, max_hold))
        # at min_hold 1 a hold is interrupted exactly when the action changes in the same state
        nxt = np.flatnonzero(starts)[1:]
        first = np.flatnonzero(starts)[:-1]
        same_ep = (ep[nxt] == ep[nxt - 1]) & ~done[nxt - 1]
        capped = nxt - first >= max_hold
        expect = same_ep & ~capped & (a[nxt] != a[nxt - 1]) & (s[nxt] == s[first])
        assert np.array_equal(cut[first], expect)


def test_bad_decision_settings_are_option_errors() -> None:
    with pytest.raises(OptionError) as info:
        macro_transitions(_S, _A, _R, _EP, _DONE, gamma=G, min_hold=0)
    assert info.value.name == "min_hold"
    with pytest.raises(OptionError) as info:
        macro_transitions(_S, _A, _R, _EP, _DONE, gamma=G, interrupted="merge")
    assert info.value.name == "interrupted"
    with pytest.raises(OptionError):
        LearnConfig(interrupted="merge")


def test_offline_tables_record_and_use_the_tasks_decision_rule(tmp_path: Path) -> None:
    log = tmp_path / "mixed.parquet"
    sim = ["sim", "--task", "shoot", "--policy", "mixed", "--episodes", "4", "--steps", "60"]
    res = CliRunner().invoke(app, [*sim, "--seed", "3", "-o", str(log)])
    assert res.exit_code == 0, res.output
    learn = ["learn", "--offline", str(log), "--task", "shoot", "--state", "current"]
    metas = {}
    for name, flags in {"default": [], "mh1": ["--min-hold", "1", "--support", "0"]}.items():
        out = tmp_path / f"{name}.parquet"
        res = CliRunner().invoke(app, [*learn, *flags, "-o", str(out)])
        assert res.exit_code == 0, res.output
        metas[name] = read_qtable(out).metadata
    # the greedy policy then holds as the table was learnt: shooting's 5 ticks, support 0.5
    assert (metas["default"]["min_hold"], metas["default"]["support"]) == (5, 0.5)
    assert (metas["mh1"]["min_hold"], metas["mh1"]["support"]) == (1, 0.0)
    # holds of at least 5 ticks: fewer of them than the log's every change
    assert metas["default"]["coverage"]["transitions"] < metas["mh1"]["coverage"]["transitions"]


# --- count-based support (SPIBB's N_wedge) and pessimism (PEVI), on the same MDP ---


@pytest.mark.parametrize(
    ("min_count", "tau", "greedy", "eligible"),
    [
        (1, 0.0, [1, 0], 4),  # every seen action has 1 or more
        (2, 0.0, [0, 0], 2),  # the single holds are out; the most taken stay
        (5, 0.0, [0, 0], 2),  # state 1's action 0 has 4 < 5 but is its most taken
        (15, 0.0, [0, 0], 2),  # above every count: the most taken actions only
        (1, 0.2, [0, 1], 3),  # with tau: both rules must hold
        (2, 0.2, [0, 0], 2),
    ],
)
def test_count_based_support_by_hand(
    min_count: int, tau: float, greedy: list[int], eligible: int
) -> None:
    off = OfflineQ(2, tol=1e-12, support=tau, min_count=min_count).fit(_transitions(), 2)
    assert off.coverage_.eligible_state_actions == eligible == int(off.eligible_.sum())
    assert off.eligible_[0, 0] and off.eligible_[1, 0]  # the most taken action always is
    v0 = 1.0 if off.eligible_[0, 1] else 0.5
    np.testing.assert_allclose(off.q_[1], [G * v0, 0.6], atol=1e-9)
    allowed = np.where(off.eligible_, off.q_, -np.inf)
    assert np.argmax(allowed, axis=1).tolist() == greedy


@pytest.mark.parametrize("c", [0.0, 0.3, 0.8])
def test_pessimism_subtracts_c_over_root_n_in_every_backup_by_hand(c: float) -> None:
    # state 0 ends the episode: Q(0, a) = r - c / sqrt(n); state 1 backs up V(0)
    q00, q01 = 0.5 - c / np.sqrt(14), 1.0 - c
    v0 = max(q00, q01)
    q10, q11 = 0.0 - c / 2 + G * v0, 0.6 - c
    off = OfflineQ(2, tol=1e-12, pessimism=c).fit(_transitions(), 2)
    np.testing.assert_allclose(off.q_, [[q00, q01], [q10, q11]], atol=1e-9)
    # at c = 0.8 the single lucky hold (1.0 - 0.8) no longer wins state 0 over
    # the 14 of 0.5 (0.5 - 0.8 / sqrt(14)); state 1 keeps action 0 (-0.14 against -0.2)
    greedy = np.argmax(off.q_, axis=1).tolist()
    assert greedy == ([0, 0] if c == 0.8 else [1, 0])


def test_count_and_pessimism_are_checked() -> None:
    with pytest.raises(ValueError, match="min_count"):
        OfflineQ(2, min_count=-1)
    for bad in (-0.1, float("nan")):
        with pytest.raises(ValueError, match="pessimism"):
            OfflineQ(2, pessimism=bad)


def _learn_discrete(
    tmp_path: Path, name: str, *flags: str
) -> tuple[str, QTableFile, dict[int, int]]:
    """``learn --offline`` on the MDP's log: its output, the table file and state ids by label."""
    log = _discrete_log(tmp_path / "mdp.parquet")
    args = ["learn", "--offline", str(log), "--state", "discrete", "--gamma", "0.9"]
    out = tmp_path / name
    res = CliRunner().invoke(app, [*args, "--tol", "1e-12", *flags, "-o", str(out)])
    assert res.exit_code == 0, res.output
    qf = read_qtable(out)
    return res.output, qf, {int(lab): i for i, lab in enumerate(qf.table.index.rows()[:, 0])}


def test_count_and_pessimism_flags_reach_the_file(tmp_path: Path) -> None:
    output, qf, sid = _learn_discrete(tmp_path, "count.parquet", "--min-count", "2")
    assert "at least 2 visits: 2 of 4 state-actions eligible" in output
    assert qf.metadata["config"]["min_count"] == 2
    assert qf.table.greedy(np.array([sid[0], sid[1]])).tolist() == [0, 0]
    # pessimism 0.3: state 0 holds action 0 18 times (the state-1 episodes end there)
    output, qf, sid = _learn_discrete(tmp_path, "pess.parquet", "--pessimism", "0.3")
    assert "pessimism 0.3 / sqrt(visits) in every backup" in output
    assert qf.metadata["config"]["pessimism"] == 0.3
    np.testing.assert_allclose(qf.table.q[sid[0], :2], [0.5 - 0.3 / np.sqrt(18), 0.7], atol=1e-9)
    np.testing.assert_allclose(qf.table.q[sid[1], :2], [-0.15 + G * 0.7, 0.3], atol=1e-9)
    # online-only flags are named, once, and the table is still learned
    res = CliRunner().invoke(
        app,
        ["learn", "--offline", str(tmp_path / "mdp.parquet"), "--state", "discrete",
         "--episodes", "5", "--plan-every", "3", "-o", str(tmp_path / "w.parquet")],
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    assert "--episodes, --plan-every only apply to online learning: ignored" in res.output
    args = ["learn", "--offline", str(tmp_path / "mdp.parquet"), "--state", "discrete"]
    for flag, bad in (("--min-count", "-1"), ("--pessimism", "nan"), ("--pessimism", "inf")):
        res = CliRunner().invoke(app, [*args, flag, bad, "-o", str(tmp_path / "b.parquet")])
        assert res.exit_code == 2, (flag, bad, res.output)
        assert not (tmp_path / "b.parquet").exists()
    with pytest.raises(OptionError) as info:
        LearnConfig(pessimism=float("inf"))
    assert info.value.name == "pessimism"
    with pytest.raises(OptionError) as info:
        LearnConfig(min_count=1.5)  # type: ignore[arg-type]
    assert info.value.name == "min_count"

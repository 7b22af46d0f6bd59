"""Quantizer edges, held-action bookkeeping, state encoders and the Q-table file."""

from __future__ import annotations

import json
from typing import Any

import jsonschema
import numpy as np
import pyarrow.parquet as pq
import pytest

from cvatool import io
from cvatool.ident import Model, estimate_states
from cvatool.rl.evaluate import wilson_interval
from cvatool.rl.macro import MacroBatch, macro_transitions
from cvatool.rl.policy import GreedyQPolicy
from cvatool.rl.qlearning import QLearner, QTable
from cvatool.rl.qtable import POLICY_KEY, QTABLE_KEY, load_schema, read_qtable, write_qtable
from cvatool.rl.quantize import LOST, Standardizer, StateIndex, quantize
from cvatool.rl.states import CurrentEncoder, CVAEncoder, DiscreteEncoder
from cvatool.rl.stream import StateStream


def test_exact_edges_go_to_the_upper_cell() -> None:
    x = [-2.0001, -2.0, -1.5, -1.0, 0.0, 0.9999, 1.0, 1.9999, 2.0, 7.0, np.nan]
    assert quantize(x).tolist() == [0, 1, 1, 2, 2, 2, 3, 3, 4, 4, LOST]


def test_standardizer_ignores_nan() -> None:
    x = np.array([[1.0, 10.0], [3.0, np.nan], [np.nan, 14.0]])
    st = Standardizer().fit(x)
    np.testing.assert_allclose(st.mean_, [2.0, 12.0])
    np.testing.assert_allclose(st.std_, [np.sqrt(2.0), np.sqrt(8.0)])


def test_state_index_is_first_seen_order() -> None:
    idx = StateIndex(2)
    assert idx.lookup([[1, 2], [0, 0], [1, 2]]).tolist() == [0, 1, 0]
    assert idx.lookup([[5, 5]], add=False).tolist() == [-1]
    assert idx.rows().tolist() == [[1, 2], [0, 0]]


def test_semi_mdp_reward_and_discount_of_a_hold() -> None:
    # one state for 3 rows with one action, then a new state: a single 3-tick hold
    g = 0.9
    tr = macro_transitions(
        [0, 0, 0, 1],
        [2, 2, 2, 2],
        [1.0, 2.0, 4.0, 0.0],
        [0] * 4,
        [False, False, False, True],
        gamma=g,
    )
    assert tr.ticks.tolist() == [3, 1]
    assert tr.reward[0] == pytest.approx(1.0 + g * 2.0 + g * g * 4.0)
    assert tr.discount[0] == pytest.approx(g**3)
    assert tr.next_state.tolist()[0] == 1


def test_cap_is_a_decision_point_in_the_same_state() -> None:
    tr = macro_transitions(
        [0] * 5 + [1], [1] * 6, [0.0] * 6, [0] * 6, [False] * 5 + [True], gamma=0.5, max_hold=2
    )
    assert tr.ticks.tolist() == [2, 2, 1, 1]
    assert tr.state.tolist() == [0, 0, 0, 1]
    assert tr.next_state.tolist()[:3] == [0, 0, 1]


def test_terminated_does_not_bootstrap_truncated_does() -> None:
    learner = QLearner(2, gamma=0.5, alpha=1.0).start(1)
    table = learner.table_
    s = table.state_ids([[0], [1]])
    table.q[s[1]] = [10.0, 4.0]
    learner.update([s[0], s[0]], [0, 1], [1.0, 1.0], [0.5, 0.5], [s[1], s[1]], [True, False])
    assert table.q[s[0], 0] == 1.0  # terminated: r only
    assert table.q[s[0], 1] == 1.0 + 0.5 * 10.0  # truncated: r + gamma^k max Q(s', .)


def test_logged_truncation_without_next_state_is_dropped() -> None:
    tr = macro_transitions(
        [0, 1], [0, 0], [0.0, 1.0], [0, 0], [False, True], gamma=0.9, truncated=[False, True]
    )
    assert len(tr) == 1 and tr.dropped_tails == 1
    tr = macro_transitions([0, 1], [0, 0], [0.0, 1.0], [0, 0], [False, True], gamma=0.9)
    assert tr.terminated.tolist() == [False, True]


def test_macro_batch_accumulates_like_the_offline_cut() -> None:
    mb = MacroBatch(2, gamma=0.9, max_hold=3)
    mb.begin(np.ones(2, dtype=bool), np.array([0, 5]), np.array([1, 2]))
    for r in ([1.0, 0.0], [1.0, 0.0]):
        mb.accumulate(np.array(r))
    dec = mb.decisions(np.array([0, 6]), np.array([False, False]))
    assert dec.tolist() == [False, True]
    mb.accumulate(np.array([1.0, 0.0]))
    assert mb.decisions(np.array([0, 6]), np.array([False, False]))[0]  # cap
    assert mb.reward[0] == pytest.approx(1 + 0.9 + 0.81)
    assert mb.discount[0] == pytest.approx(0.9**3)


def _toy_doc(l_: int = 2) -> dict[str, Any]:
    """A model document with a random estimator (the learner uses nothing else of it)."""
    rng = np.random.default_rng(0)
    m, p, n = 2, 2, 3
    return {
        "contract": "1",
        "agent": "ball",
        "inputs": ["u.v", "u.phi"],
        "outputs": ["y.ball.xc", "y.ball.yc"],
        "m": m,
        "p": p,
        "l": l_,
        "k": l_,
        "n": n,
        "n_over_p": 1.5,
        "n_samples": 10,
        "theta": {
            "A": np.eye(n).tolist(),
            "B": np.zeros((n, m)).tolist(),
            "C": np.zeros((p, n)).tolist(),
            "D": np.zeros((p, m)).tolist(),
        },
        "noise_covariance": np.eye(p).tolist(),
        "estimator": {
            "matrix": rng.normal(size=(n, l_ * (m + p))).tolist(),
            "past_mean": rng.normal(size=l_ * (m + p)).tolist(),
            "layout": "u(t-1..t-l),y(t-1..t-l)",
        },
        "canonical_correlations": [0.9, 0.5, 0.1],
        "search": [],
        "input_mean": [0.0, 0.0],
        "output_mean": [0.0, 0.0],
        "output_variance": [1.0, 1.0],
    }


def _toy_estimator(l_: int = 2) -> Model:
    return io.model_from_dict(_toy_doc(l_), "toy", sha256="0" * 64)


def test_cva_state_is_eq5_on_the_past_window_and_lost_when_incomplete() -> None:
    est = _toy_estimator()
    enc = CVAEncoder([est], bins=[0.0])
    rng = np.random.default_rng(1)
    u = rng.integers(-1, 2, size=(6, 2)).astype(float)
    y = rng.normal(size=(6, 2))
    y[4, 1] = np.nan
    mu = enc.mu(*_windows(enc, u, y))
    t = 3  # p(3) = [u(2); u(1); y(2); y(1)]
    past = np.concatenate([u[2], u[1], y[2], y[1]])
    np.testing.assert_allclose(mu[t], est.estimator @ (past - est.past_mean))
    assert np.isnan(mu[:2]).all()  # episode start: window incomplete
    assert np.isnan(mu[5]).all() and np.isfinite(mu[4]).all()  # y(4) NaN spoils only p(5), p(6)
    codes = enc.encode_log(u, y, np.zeros(6, dtype=int))
    assert (codes[:2] == LOST).all()


def _windows(enc: CVAEncoder, u: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, ...]:
    t, h = len(u), enc.history
    yh = np.full((t, h + 1, y.shape[1]), np.nan)
    uh = np.full((t, h, u.shape[1]), np.nan)
    for j in range(h + 1):
        yh[j:, j] = y[: t - j]
    for j in range(h):
        uh[j + 1 :, j] = u[: t - j - 1]
    return uh, yh, np.arange(t) + 1


def test_online_stream_gives_the_same_codes_as_the_log() -> None:
    enc = CVAEncoder([_toy_estimator()], bins=[-0.5, 0.5], use_current_frame=True)
    rng = np.random.default_rng(2)
    steps = 12
    u = rng.integers(-1, 2, size=(steps, 2)).astype(float)
    y = rng.normal(size=(steps + 1, 2))
    episode = np.array([0] * 7 + [1] * 6)
    ended_after = np.zeros(steps, dtype=bool)
    ended_after[5] = True  # the row 6 observation is the final one of episode 0
    stream = StateStream(enc, ["y.ball.xc", "y.ball.yc"], 1)
    online = [stream.reset(y[:1])[0]]
    for t in range(steps):
        if ended_after[t]:  # autoreset: obs is the new episode's first, final_obs the last
            codes, final = stream.step(u[t : t + 1], y[t + 2 : t + 3], [True], y[t + 1 : t + 2])
            online += [final[0], codes[0]]
            break
        codes, _ = stream.step(u[t : t + 1], y[t + 1 : t + 2], [False])
        online.append(codes[0])
    log_codes = enc.encode_log(u[:8], y[:8], episode[:8])
    np.testing.assert_array_equal(np.array(online), log_codes)


def test_current_and_discrete_encoders() -> None:
    st = Standardizer()
    st.mean_, st.std_ = np.array([100.0]), np.array([10.0])
    cur = CurrentEncoder(["y.ball.xc"], st)
    assert cur.encode_log(
        np.zeros((3, 0)), [[79.0], [110.0], [np.nan]], [0, 0, 0]
    ).ravel().tolist() == [0, 3, LOST]
    disc = DiscreteEncoder(["y.grid.s"])
    assert disc.encode_log(np.zeros((2, 0)), [[3.0], [np.nan]], [0, 0]).ravel().tolist() == [
        3,
        LOST,
    ]


def test_qtable_round_trip_and_schema(tmp_path) -> None:  # type: ignore[no-untyped-def]
    enc = CVAEncoder([_toy_estimator()])
    table = QTable(StateIndex(3), 7)
    s = table.state_ids([[0, 1, 2], [-1, -1, -1], [4, 4, 0]])
    table.q[s[0], 3] = 0.25
    table.visits[s[0], 3] = 7
    table.q[s[2], 6] = -0.5
    table.visits[s[2], 6] = 2
    info = {
        "mode": "online",
        "task": "shoot",
        "gamma": 0.9,
        "max_hold": 50,
        "agents": ["ball"],
        "models": {"ball": "0" * 64},
        "seeds": {"learn": 3},
        "fallback": "nearest",
        "alpha": {"value": None, "power": 0.8, "floor": 0.01},
    }
    path = tmp_path / "q.parquet"
    meta = write_qtable(path, table, enc, info)
    jsonschema.validate(meta, load_schema())
    stored = json.loads(pq.ParquetFile(path).schema_arrow.metadata[QTABLE_KEY.encode()])
    assert stored == meta
    back = read_qtable(path)
    ids = back.table.index.lookup([[0, 1, 2], [4, 4, 0], [-1, -1, -1]], add=False)
    assert ids[2] == -1  # no seen action: not stored
    assert back.table.q[ids[0], 3] == 0.25 and back.table.visits[ids[0], 3] == 7
    assert back.table.q[ids[1], 6] == -0.5 and back.table.visits[ids[1], 6] == 2
    assert isinstance(back.encoder, CVAEncoder)
    np.testing.assert_array_equal(back.encoder.models[0].estimator, enc.models[0].estimator)
    restored = back.encoder.models[0]
    assert isinstance(restored, Model) and restored.sha256 == "0" * 64


def test_current_table_carries_the_sims_policy_spec(tmp_path) -> None:  # type: ignore[no-untyped-def]
    st = Standardizer()
    st.mean_, st.std_ = np.array([128.0]), np.array([64.0])
    enc = CurrentEncoder(["y.ball.xc"], st)
    table = QTable(StateIndex(1), 7)
    table.state_ids([[2]])
    table.visits[0, 0] = 1
    path = tmp_path / "q.parquet"
    write_qtable(path, table, enc, {"mode": "online"})
    spec = json.loads(pq.ParquetFile(path).schema_arrow.metadata[POLICY_KEY.encode()])
    assert spec == {"features": ["y.ball.xc"], "edges": [[0.0, 64.0, 192.0, 256.0]]}


def test_greedy_policy_uses_seen_actions_and_the_stuck_rule() -> None:
    enc = DiscreteEncoder(["y.grid.s"])
    table = QTable(StateIndex(1), 3)
    table.state_ids([[0], [1]])
    table.q[0] = [0.0, 0.5, 0.2]
    table.visits[0] = [0, 3, 3]  # action 0 unseen; its zero must not win ... nor matter
    table.q[1] = [-1.0, -2.0, -3.0]
    table.visits[1] = [1, 1, 1]
    pol = GreedyQPolicy(table, enc, max_hold=2)
    obs = np.array([[0.0], [1.0], [7.0]])
    a = pol.reset(obs, ["y.grid.s"])
    assert a[:2].tolist() == [1, 0]
    assert pol.fallbacks_ == 1 and a[2] == 0  # state 7: nearest known state is 1 -> action 0
    a = pol.step(obs, np.zeros(3, dtype=bool), None)
    assert a[:2].tolist() == [1, 0]
    a = pol.step(obs, np.zeros(3, dtype=bool), None)  # cap in the same state: next best
    assert a[:2].tolist() == [2, 1]


def test_wilson_interval_matches_the_formula() -> None:
    lo, hi = wilson_interval(0, 20)
    assert lo == 0.0 and hi == pytest.approx(1.959964**2 / (20 + 1.959964**2), rel=1e-6)


def test_cva_state_matches_the_model_modules_estimate_states() -> None:
    # The encoder's running windows and the log's lagged rows give the same Eq. 5 states.
    est = _toy_estimator(l_=2)
    rng = np.random.default_rng(5)
    u = rng.integers(-1, 2, size=(40, 2)).astype(float)
    y = rng.normal(size=(40, 2))
    y[17] = np.nan
    episode = np.repeat([0, 1], 20)
    ours = CVAEncoder([est]).mu(*_windows_ep(CVAEncoder([est]), u, y, episode))
    theirs = estimate_states(est, u, y, episode)
    np.testing.assert_allclose(ours, theirs, equal_nan=True, atol=1e-12)


def _windows_ep(
    enc: CVAEncoder, u: np.ndarray, y: np.ndarray, episode: np.ndarray
) -> tuple[np.ndarray, ...]:
    uh, yh, _ = _windows(enc, u, y)
    starts = np.r_[True, episode[1:] != episode[:-1]]
    first = np.flatnonzero(starts)
    n_hist = np.arange(len(u)) - first[np.cumsum(starts) - 1] + 1
    return uh, yh, n_hist


def test_inputs_at_mean_makes_mu_independent_of_the_actions() -> None:
    est = _toy_estimator(l_=2)
    enc = CVAEncoder([est], inputs_at_mean=True, use_current_frame=True)
    rng = np.random.default_rng(9)
    y = rng.normal(size=(8, 2))
    u1 = rng.integers(-1, 2, size=(8, 2)).astype(float)
    u2 = rng.integers(-1, 2, size=(8, 2)).astype(float)
    mu1 = enc.mu(*_windows(enc, u1, y))
    mu2 = enc.mu(*_windows(enc, u2, y))
    np.testing.assert_allclose(mu1, mu2, equal_nan=True)
    # mu(t+1) with every input at its mean: only the y blocks [y(t); y(t-1)] act
    t = 4
    past = np.concatenate([est.past_mean[:4], y[t], y[t - 1]])
    np.testing.assert_allclose(mu1[t], est.estimator @ (past - est.past_mean))


def test_min_hold_delays_the_decision_of_a_state_change() -> None:
    mb = MacroBatch(1, gamma=0.9, max_hold=10, min_hold=3)
    mb.begin(np.ones(1, dtype=bool), np.array([0]), np.array([1]))
    out = []
    for _ in range(4):
        mb.accumulate(np.zeros(1))
        out.append(bool(mb.decisions(np.array([7]), np.array([False]))[0]))
    assert out == [False, False, True, True]
    assert mb.decisions(np.array([7]), np.array([True]))[0]  # an episode end always decides


def test_lost_memory_recodes_the_last_seen_cells_online_as_in_the_log() -> None:
    st = Standardizer()
    st.mean_, st.std_ = np.array([0.0, 0.0]), np.array([1.0, 1.0])
    enc = CurrentEncoder(["y.ball.xc", "y.ball.yc"], st, remember_lost=True)
    nan = np.nan
    y = np.array(
        [
            [nan, nan],
            [-3.0, 0.0],
            [nan, nan],
            [nan, nan],
            [1.5, 2.5],
            [nan, nan],
            [nan, nan],
            [0.0, 0.0],
        ]
    )
    episode = np.array([0, 0, 0, 0, 0, 0, 1, 1])
    log_codes = enc.encode_log(np.zeros((8, 0)), y, episode)
    assert log_codes.tolist() == [
        [LOST, LOST],
        [0, 2],
        [-2, -4],
        [-2, -4],
        [3, 4],
        [-5, -6],
        [LOST, LOST],
        [2, 2],
    ]
    stream = StateStream(enc, ["y.ball.xc", "y.ball.yc"], 1)
    online = [stream.reset(y[:1])[0]]
    for t in range(1, 8):
        if t == 6:  # episode 0 ended after row 5: obs = row 6, final_obs = row 5 again
            codes, _ = stream.step(np.zeros((1, 0)), y[6:7], [True], y[5:6])
        else:
            codes, _ = stream.step(np.zeros((1, 0)), y[t : t + 1], [False])
        online.append(codes[0])
    assert np.array(online).tolist()[:6] == log_codes.tolist()[:6]
    assert np.array(online).tolist()[6:] == log_codes.tolist()[6:]


def test_wilson_interval_holds_the_rate_at_the_ends() -> None:
    for k, n in ((0, 100), (100, 100), (0, 1000)):
        lo, hi = wilson_interval(k, n)
        assert lo <= k / n <= hi

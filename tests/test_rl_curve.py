"""Learning curves: window rates against a plain loop, log outcomes by hand, the CLI's plot."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from test_rl_mdp import grid_frame, random_mdp, rollout_log
from typer.testing import CliRunner

from cvatool.cli import app
from cvatool.rl.curve import log_outcomes, logs_outcomes, success_curve
from cvatool.rl.evaluate import wilson_interval


def test_window_rates_equal_a_plain_loop_and_the_remainder_joins_the_last():
    rng = np.random.default_rng(5)
    s = rng.random(103) < 0.3
    c = success_curve(s, window=10)
    want_rate, want_x = [], []
    for k in range(10):  # 10 windows; the last holds episodes 91..103
        stop = 103 if k == 9 else 10 * (k + 1)
        part = s[10 * k : stop]
        want_rate.append(sum(part) / len(part))
        want_x.append(float(stop))
    assert c.rate.tolist() == pytest.approx(want_rate)
    assert c.x.tolist() == want_x
    lo, hi = wilson_interval(int(s[90:].sum()), 13)
    assert (c.low[-1], c.high[-1]) == pytest.approx((lo, hi))
    assert np.all(c.low <= c.rate) and np.all(c.rate <= c.high)


def test_default_window_and_positions():
    c = success_curve(np.ones(1000, bool))
    assert c.window == 20 and len(c.x) == 50 and np.all(c.rate == 1.0)
    t = np.linspace(0.5, 99.5, 4)
    c = success_curve([0, 1, 1, 0], t, window=2, xlabel="log time (s)")
    assert c.x.tolist() == [t[1], t[3]] and c.rate.tolist() == [0.5, 0.5]
    with pytest.raises(ValueError, match="no episodes"):
        success_curve([])
    with pytest.raises(ValueError, match="window"):
        success_curve([1, 0], window=0)
    with pytest.raises(ValueError, match="3 positions for 2"):
        success_curve([1, 0], [1.0, 2.0, 3.0])


def test_log_outcomes_by_hand():
    # episodes 7 and 3 interleave; 7 starts first; 3 has the only positive reward
    table = pd.DataFrame(
        {
            "episode": [7, 7, 3, 7, 3, 5],
            "reward": [0.0, np.nan, 0.0, -1.0, 1.0, 0.0],
            "timestamp": [10**9, 2 * 10**9, 3 * 10**9, 4 * 10**9, 6 * 10**9, 9 * 10**9],
        }
    )
    success, end = log_outcomes(table)
    assert success.tolist() == [False, True, False]  # in start order: 7, 3, 5
    assert end is not None and end.tolist() == [3.0, 5.0, 8.0]  # seconds from the first stamp
    success, end = log_outcomes(table.drop(columns="timestamp"))
    assert success.tolist() == [False, True, False] and end is None
    with pytest.raises(ValueError, match="no reward"):
        log_outcomes(table.drop(columns="reward"))


def test_logs_outcomes_continue_the_time_axis():
    one = pd.DataFrame(
        {"episode": [0, 0, 1], "reward": [0.0, 1.0, 0.0], "timestamp": [0, 10**9, 3 * 10**9]}
    )
    two = pd.DataFrame(
        {"episode": [4, 4], "reward": [1.0, 0.0], "timestamp": [5 * 10**9, 7 * 10**9]}
    )
    success, end = logs_outcomes([one, two])
    assert success.tolist() == [True, False, True]
    assert end is not None and end.tolist() == [1.0, 3.0, 5.0]  # the second log starts at 3 s
    success, end = logs_outcomes([one, two.drop(columns="timestamp")])
    assert success.tolist() == [True, False, True] and end is None  # not every log is timed


def _grid_log(tmp_path: Path) -> Path:
    rng = np.random.default_rng(3)
    p, r, terminal = random_mdp(5, 3, rng, deterministic=True)
    path = tmp_path / "grid.parquet"
    grid_frame(rollout_log(p, r, terminal, 200, rng), dt_ns=200_000_000).to_parquet(path)
    return path


def test_learn_plot_file_draws_the_logged_episodes_over_log_time(tmp_path):
    log = _grid_log(tmp_path)
    args = [
        "learn",
        "--offline",
        str(log),
        "--state",
        "discrete",
        "-o",
        str(tmp_path / "q.parquet"),
    ]
    res = CliRunner().invoke(app, [*args, "--plot-file", str(tmp_path / "curve.png")])
    assert res.exit_code == 0, res.stderr
    assert (tmp_path / "curve.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    bad = CliRunner().invoke(app, [*args, "--plot-file", str(tmp_path / "curve.txt")])
    assert bad.exit_code == 2 and "plot must be .png, .svg or .pdf" in bad.stderr
    assert not (tmp_path / "curve.txt").exists()


def test_online_history_is_every_episode_in_order():
    from cvatool import sim
    from cvatool.rl.online import OnlineQLearning
    from cvatool.rl.quantize import Standardizer
    from cvatool.rl.states import CurrentEncoder

    env = sim.VecSoccerEnv(8, task="shoot", seed=0)
    st0 = Standardizer()
    st0.mean_, st0.std_ = np.array([128.0, 120.0]), np.array([60.0, 60.0])
    enc = CurrentEncoder(["y.ball.xc", "y.ball.yc"], st0)
    ol = OnlineQLearning(enc, episodes=40, seed=0, refit=False).fit(env)
    st = ol.stats_
    assert len(st.history) == st.episodes >= 40
    assert int(st.history.sum()) == st.successes
    tail = st.history[-max(1, len(st.history) // 10) :]
    assert math.isclose(st.last_success_rate, float(np.mean(tail)))

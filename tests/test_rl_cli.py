"""`cvatool learn` and `cvatool evaluate`: one-line errors, and offline learning end to end."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from test_rl_mdp import grid_frame, random_mdp, rollout_log, value_iteration
from typer.testing import CliRunner

from cvatool.cli import app
from cvatool.rl.evaluate import evaluate_table
from cvatool.rl.qtable import read_qtable

ENV = {"TTY_COMPATIBLE": "0", "NO_COLOR": "1"}


def _run(args: list[str]):  # type: ignore[no-untyped-def]
    return CliRunner().invoke(app, args, env=ENV)


def _write_model(
    folder: Path,
    agent: str,
    outputs: list[str],
    file_agent: str | None = None,
    contract: str = "1",
) -> None:
    """A CONTRACT 3 model file with a random estimator (what the learner uses)."""
    rng = np.random.default_rng(0)
    l_, m, p, n = 1, 2, len(outputs), 2
    doc = {
        "contract": contract,
        "agent": agent,
        "inputs": ["u.v", "u.phi"],
        "outputs": outputs,
        "l": l_,
        "k": 1,
        "n": n,
        "m": m,
        "p": p,
        "n_over_p": n / p,
        "n_samples": 100,
        "theta": {
            "A": np.eye(n).tolist(),
            "B": np.zeros((n, m)).tolist(),
            "C": np.zeros((p, n)).tolist(),
            "D": np.zeros((p, m)).tolist(),
        },
        "noise_covariance": np.eye(p).tolist(),
        "canonical_correlations": [0.9, 0.5],
        "search": [],
        "estimator": {
            "matrix": rng.normal(size=(n, l_ * (m + p))).tolist(),
            "past_mean": np.zeros(l_ * (m + p)).tolist(),
            "layout": "u(t-1..t-l),y(t-1..t-l)",
        },
        "output_mean": [0.0] * p,
        "output_variance": [1.0] * p,
    }
    (folder / f"{file_agent or agent}.json").write_text(json.dumps(doc))


def _ball_log(path: Path, with_reward: bool = True) -> None:
    rng = np.random.default_rng(1)
    t = 400
    acts = np.array([(1, 0), (1, 1), (1, -1), (0, 0), (-1, 0), (-1, 1), (-1, -1)], dtype=float)
    a = rng.integers(0, 7, size=t)
    df = pd.DataFrame(
        {
            "episode": np.repeat([0, 1], t // 2).astype(np.int64),
            "u.v": acts[a, 0],
            "u.phi": acts[a, 1],
            "y.ball.xc": rng.normal(size=t),
            "y.ball.yc": rng.normal(size=t),
        }
    )
    if with_reward:
        df["reward"] = (rng.random(t) < 0.05).astype(float)
        df["done"] = np.zeros(t, dtype=bool)
        df.loc[[t // 2 - 1, t - 1], "done"] = True
    df.to_parquet(path)


def test_offline_log_without_reward_is_a_one_line_error(tmp_path: Path) -> None:
    log = tmp_path / "explore.parquet"
    _ball_log(log, with_reward=False)
    _write_model(tmp_path, "ball", ["y.ball.xc", "y.ball.yc"])
    res = _run(
        [
            "learn",
            "--offline",
            str(log),
            "--models",
            str(tmp_path),
            "--task",
            "pass",
            "--agents",
            "ball",
            "-o",
            str(tmp_path / "q.parquet"),
        ]
    )
    assert res.exit_code == 1
    assert res.stderr == (
        f"cvatool: error: {log}: no 'reward' column: offline learning needs rewards\n"
    )
    assert not (tmp_path / "q.parquet").exists()


def test_models_of_another_agent_set_are_a_one_line_error(tmp_path: Path) -> None:
    _write_model(tmp_path, "ball", ["y.ball.xc", "y.ball.yc"])
    _write_model(tmp_path, "agent", ["y.agent.m1x", "y.agent.m1y"])
    res = _run(
        [
            "learn",
            "--task",
            "shoot",
            "--models",
            str(tmp_path),
            "--episodes",
            "1",
            "--agents",
            "ball,goal,line",
            "-o",
            str(tmp_path / "q.parquet"),
        ]
    )
    assert res.exit_code == 1
    assert res.stderr.startswith(
        f"cvatool: error: {tmp_path}: no model for goal, line: task "
        f"'shoot' needs models of ball, goal, line"
    )
    assert res.stderr.count("\n") == 1


def test_a_model_file_of_another_agent_is_a_one_line_error(tmp_path: Path) -> None:
    for agent in ("ball", "goal"):
        _write_model(tmp_path, agent, [f"y.{agent}.a", f"y.{agent}.b"])
    _write_model(tmp_path, "goal", ["y.goal.a", "y.goal.b"], file_agent="line")
    res = _run(
        [
            "learn",
            "--task",
            "shoot",
            "--models",
            str(tmp_path),
            "--episodes",
            "1",
            "--agents",
            "ball,goal,line",
            "-o",
            str(tmp_path / "q.parquet"),
        ]
    )
    assert res.exit_code == 1
    assert res.stderr == (
        f"cvatool: error: {tmp_path / 'line.json'}: is the model of agent 'goal', expected 'line'\n"
    )


def test_learn_refuses_a_model_of_another_contract_version_as_classify_does(tmp_path: Path) -> None:
    # One loader for every command: a "contract": "99" model is refused by both.
    _write_model(tmp_path, "ball", ["y.ball.xc", "y.ball.yc"], contract="99")
    problem = "contract version '99' is not supported (expected '1')"
    res = _run(
        [
            "learn",
            "--task",
            "shoot",
            "--agents",
            "ball",
            "--models",
            str(tmp_path),
            "--episodes",
            "1",
            "-o",
            str(tmp_path / "q.parquet"),
        ]
    )
    assert res.exit_code == 1
    assert res.stderr == f"cvatool: error: {tmp_path / 'ball.json'}: {problem}\n"
    res = _run(["classify", str(tmp_path / "ball.json")])
    assert res.exit_code == 1
    assert res.stderr == f"cvatool: error: {tmp_path / 'ball.json'}: {problem}\n"
    assert not (tmp_path / "q.parquet").exists()


def test_evaluate_a_file_that_is_not_a_qtable(tmp_path: Path) -> None:
    bad = tmp_path / "q.parquet"
    bad.write_text("not parquet")
    res = _run(["evaluate", "--policy", str(bad), "--task", "shoot", "--episodes", "1"])
    assert res.exit_code == 1
    assert res.stderr.startswith(f"cvatool: error: {bad}: cannot read Q-table")
    assert res.stderr.count("\n") == 1


def test_offline_cli_on_a_discrete_log_reaches_value_iteration(tmp_path: Path) -> None:
    rng = np.random.default_rng(21)
    p, r, terminal = random_mdp(5, 3, rng, deterministic=True)
    gamma = 0.9
    q_star = value_iteration(p, r, terminal, gamma)
    log = rollout_log(p, r, terminal, 300, rng)
    df = grid_frame(log)
    # a time-limit end is not `done` (the contract has no truncated flag): its tail is dropped
    path = tmp_path / "grid.parquet"
    df.to_parquet(path)
    out = tmp_path / "q.parquet"
    res = _run(
        [
            "learn",
            "--offline",
            str(path),
            "--state",
            "discrete",
            "--gamma",
            str(gamma),
            "--tol",
            "1e-12",
            "-o",
            str(out),
            "--json",
        ]
    )
    assert res.exit_code == 0, res.stderr
    summary = json.loads(res.stdout)
    assert summary["converged"] is True
    qf = read_qtable(out)
    labels = qf.table.index.rows()[:, 0]
    for sid, label in enumerate(labels.tolist()):
        seen = qf.table.visits[sid, :3] > 0
        assert not qf.table.visits[sid, 3:].any()
        np.testing.assert_allclose(qf.table.q[sid, :3][seen], q_star[label, seen], atol=1e-9)


@pytest.mark.parametrize("args", [["--state", "bogus"], ["--task", "dance"]])
def test_usage_errors_exit_2(tmp_path: Path, args: list[str]) -> None:
    res = _run(["learn", *args, "--models", str(tmp_path), "-o", str(tmp_path / "q.parquet")])
    assert res.exit_code == 2


@pytest.mark.parametrize("state", ["current", "cva"])
def test_online_learn_then_evaluate_in_the_simulator(tmp_path: Path, state: str) -> None:
    pytest.importorskip("cvatool.sim")
    _write_model(tmp_path, "ball", ["y.ball.xc", "y.ball.yc"])
    out = tmp_path / "q.parquet"
    res = _run(
        [
            "learn",
            "--task",
            "shoot",
            "--agents",
            "ball",
            "--state",
            state,
            "--models",
            str(tmp_path),
            "--episodes",
            "16",
            "--num-envs",
            "8",
            "--seed",
            "3",
            "-o",
            str(out),
            "--json",
        ]
    )
    assert res.exit_code == 0, res.stderr
    summary = json.loads(res.stdout)
    assert summary["mode"] == "online" and summary["agents"] == ["ball"]
    meta = read_qtable(out).metadata
    assert meta["models"]["ball"]  # the model file's sha256
    seeds = meta["seeds"]  # spawned from one SeedSequence: the sim and exploration differ
    assert seeds["learn"] == 3 and seeds["env"] != seeds["explore"]
    assert meta["config"]["gamma"] == 0.99 and meta["config"]["min_hold"] is None
    assert meta["min_hold"] == 5  # the shooting task's default (LearnConfig.min_hold_for)
    res = _run(
        [
            "evaluate",
            "--policy",
            str(out),
            "--episodes",
            "8",
            "--num-envs",
            "4",
            "--seed",
            "4",
            "--json",
        ]
    )
    assert res.exit_code == 0, res.stderr
    doc = json.loads(res.stdout)
    assert doc["task"] == "shoot" and doc["episodes"] == 8
    assert doc["ci_low"] <= doc["success_rate"] <= doc["ci_high"]
    # the library's in-memory evaluation of the same table runs the same episodes
    qf = read_qtable(out)
    ev = evaluate_table(qf.table, qf.encoder, "shoot", episodes=8, num_envs=4, seed=4)
    assert (ev.successes, ev.mean_steps, ev.decisions) == (
        doc["successes"],
        doc["mean_steps"],
        doc["decisions"],
    )


def test_evaluate_a_baseline_needs_a_task() -> None:
    # A missing option is a usage error (exit 2) naming the flag, from the library's OptionError.
    res = _run(["evaluate", "--policy", "scripted", "--episodes", "4"])
    assert res.exit_code == 2
    assert "Invalid value for '--task': the scripted baseline needs a task" in res.stderr
    assert "Traceback" not in res.output


def test_a_learnt_table_used_as_sim_policy_keeps_its_holds(tmp_path: Path) -> None:
    """`--policy PATH` / `policy:PATH` drive with the holds the table was learnt with."""
    from cvatool.rl import greedy_policy_factory

    _write_model(tmp_path, "ball", ["y.ball.xc", "y.ball.yc"])
    out = tmp_path / "q.parquet"
    res = _run(
        [
            "learn",
            "--task",
            "shoot",
            "--agents",
            "ball",
            "--state",
            "current",
            "--models",
            str(tmp_path),
            "--episodes",
            "8",
            "--num-envs",
            "4",
            "--min-hold",
            "4",
            "--max-hold",
            "30",
            "--seed",
            "1",
            "-o",
            str(out),
        ]
    )
    assert res.exit_code == 0, res.stderr
    factory = greedy_policy_factory(out)
    assert factory is not None
    policy = factory.make(0)
    assert (policy.min_hold, policy.max_hold) == (4, 30)


def test_sim_is_given_a_cva_tables_greedy_policy_for_both_robots(tmp_path: Path) -> None:
    # The simulator never imports the learner: the command hands it policy objects.
    _write_model(tmp_path, "ball", ["y.ball.xc", "y.ball.yc"])
    q = tmp_path / "q.parquet"
    res = _run(
        [
            "learn",
            "--task",
            "shoot",
            "--agents",
            "ball",
            "--models",
            str(tmp_path),
            "--episodes",
            "8",
            "--num-envs",
            "4",
            "--seed",
            "1",
            "-o",
            str(q),
        ]
    )
    assert res.exit_code == 0, res.stderr
    log = tmp_path / "x.parquet"
    res = _run(
        [
            "sim",
            "--task",
            "pass",
            "--opponent",
            f"policy:{q}",
            "--policy",
            str(q),
            "--episodes",
            "2",
            "--steps",
            "20",
            "-o",
            str(log),
        ]
    )
    assert res.exit_code == 0, res.stderr
    from cvatool import io

    meta = io.read_log(log).metadata
    assert meta["cvatool.sim.policy"] == str(q)
    assert meta["cvatool.sim.opponent"] == f"policy:{q}"


def test_default_dims_skip_a_state_without_the_ball_but_given_dims_do_not(tmp_path: Path) -> None:
    from cvatool.errors import OptionError
    from cvatool.rl.config import LearnConfig
    from cvatool.rl.learn import make_encoder

    _write_model(tmp_path, "goal", ["y.goal.a", "y.goal.b"])
    enc, ests = make_encoder("shoot", tmp_path, LearnConfig(agents=("goal",)))
    assert [e.agent for e in ests] == ["goal"] and enc.state_columns
    with pytest.raises(OptionError) as info:
        make_encoder("shoot", tmp_path, LearnConfig(agents=("goal",), dims=(("ball", 1),)))
    assert info.value.name == "dims"


def test_prior_visits_flag_shrinks_the_offline_means_by_hand(tmp_path: Path) -> None:
    # two states; 3 episodes 0 -a0-> 1 -a1-> end with reward 1, 1 episode 0 -a1-> 1 -a0-> end, 0
    eps = [(0, 1, 0.0, 1.0)] * 3 + [(1, 0, 0.0, 0.0)]
    rows = []
    for e, (a_first, a_second, r_first, r_second) in enumerate(eps):
        rows.append((e, float(a_first), 0.0, r_first, False))
        rows.append((e, float(a_second), 1.0, r_second, True))
    df = pd.DataFrame(rows, columns=["episode", "u.a", "y.grid.s", "reward", "done"])
    path = tmp_path / "two.parquet"
    df.to_parquet(path)
    out = tmp_path / "q.parquet"
    base = ["learn", "--offline", str(path), "--state", "discrete", "--gamma", "0.9"]
    res = _run([*base, "--tol", "1e-12", "--prior-visits", "1", "-o", str(out)])
    assert res.exit_code == 0, res.stderr
    qf = read_qtable(out)
    assert qf.metadata["config"]["prior_visits"] == 1.0
    q = {int(lab): qf.table.q[sid] for sid, lab in enumerate(qf.table.index.rows()[:, 0])}
    # Q = sum of targets / (visits + 1): Q(1,a1) = 3 / 4, Q(1,a0) = 0 / 2,
    # Q(0,a0) = 3 * 0.9 * 0.75 / 4, Q(0,a1) = 0.9 * 0.75 / 2
    np.testing.assert_allclose(q[1][:2], [0.0, 0.75], atol=1e-9)
    np.testing.assert_allclose(q[0][:2], [3 * 0.9 * 0.75 / 4, 0.9 * 0.75 / 2], atol=1e-9)


def test_flags_the_mode_does_not_read_are_named_in_one_warning(tmp_path: Path) -> None:
    pytest.importorskip("cvatool.sim")
    _write_model(tmp_path, "ball", ["y.ball.xc", "y.ball.yc"])
    args = ["learn", "--task", "shoot", "--agents", "ball", "--models", str(tmp_path)]
    args += ["--episodes", "4", "--num-envs", "4", "--seed", "3"]
    res = _run([*args, "-o", str(tmp_path / "a.parquet")])
    assert res.exit_code == 0, res.stderr
    assert "warning" not in res.stderr
    res = _run([*args, "--support", "0.2", "--pessimism", "0.1", "-o", str(tmp_path / "b.parquet")])
    assert res.exit_code == 0, res.stderr
    line = "cvatool: warning: --support, --pessimism only apply to --offline learning: ignored"
    assert line + "\n" in res.stderr  # one line, not wrapped
    assert (tmp_path / "b.parquet").exists()

"""`cvatool sim` through typer's CliRunner."""

from __future__ import annotations

import io as stdio
import json
import re

import pandas as pd
import pytest
from typer.testing import CliRunner

from cvatool import io
from cvatool.cli import app
from cvatool.contract import Log


@pytest.fixture(autouse=True)
def _no_tty(monkeypatch):
    monkeypatch.setenv("TTY_COMPATIBLE", "0")


def invoke(*args):
    return CliRunner().invoke(app, list(args))


def test_sim_writes_an_mcap_log(tmp_path):
    out = tmp_path / "log.mcap"
    r = invoke(
        "sim",
        "--task",
        "explore",
        "--opponent",
        "random",
        "--episodes",
        "2",
        "--steps",
        "50",
        "--seed",
        "0",
        "-o",
        str(out),
    )
    assert r.exit_code == 0, r.stderr
    assert r.stdout.startswith(f"{out}: 100 rows, 2 episodes (mcap) in ")  # the summary
    log = io.read_log(out)
    assert len(log.table) == 100 and log.metadata["cvatool.sim.opponent"] == "random"
    # the MCAP form carries the ground truth and truncated, as Parquet does
    assert "truncated" in log.table.columns and "truth.agent.theta" in log.table.columns
    back = tmp_path / "log.parquet"
    assert invoke("convert", str(out), str(back)).exit_code == 0
    pd.testing.assert_frame_equal(io.read_log(back).table, log.table)


def test_sim_parquet_carries_truth_and_inspect_shows_it(tmp_path):
    out = tmp_path / "log.parquet"
    r = invoke(
        "sim",
        "--opponent",
        "forward-left",
        "--episodes",
        "5",
        "--steps",
        "400",
        "--seed",
        "1",
        "-o",
        str(out),
    )
    assert r.exit_code == 0, r.stderr
    log = io.read_log(out)
    assert log.table["truncated"].tolist() == ([False] * 399 + [True]) * 5
    assert log.agents == ["ball", "goal", "line", "agent"]  # truth.* are not agents
    r = invoke("inspect", str(out), "--json")
    assert r.exit_code == 0, r.stderr
    cols = {c["name"]: c for c in json.loads(r.stdout)["columns"]}
    assert cols["truth.agent.theta"]["kind"] == "truth"
    assert cols["truth.agent.theta"]["agent"] == "agent"
    assert cols["truncated"]["observed"] == 5
    r = invoke("inspect", str(out))
    assert re.search(r"truth\.agent\.theta +│ truth ", r.stdout) and "5 true" in r.stdout
    # and so does its MCAP form
    r = invoke("convert", str(out), str(tmp_path / "x.mcap"))
    assert r.exit_code == 0, r.stderr
    pd.testing.assert_frame_equal(io.read_log(tmp_path / "x.mcap").table, log.table)
    # analysis ignores truth.*: identifying with or without them gives the same model
    plain = tmp_path / "plain.parquet"
    io.write_log(
        Log(
            table=log.table.drop(columns=[c for c in log.table.columns if c.startswith("truth.")]),
            metadata=log.metadata,
        ),
        plain,
    )
    a = invoke("identify", str(out), "--agent", "ball", "--json")
    b = invoke("identify", str(plain), "--agent", "ball", "--json")
    assert a.exit_code == b.exit_code == 0, a.stderr
    assert a.stdout.replace(str(out), "X") == b.stdout.replace(str(plain), "X")


def test_sim_set_and_parquet_on_stdout():
    r = invoke(
        "sim",
        "--task",
        "shoot",
        "--policy",
        "scripted",
        "--steps",
        "20",
        "--set",
        "ball.friction=0.2",
        "--set",
        "camera.noise_px=0",
        "-o",
        "-",
    )
    assert r.exit_code == 0, r.stderr
    table = pd.read_parquet(stdio.BytesIO(r.stdout_bytes))
    assert len(table) <= 20 and "y.agent.m1x" not in table


def _flat(text):
    """An error message with typer's box and line breaks taken out."""
    return " ".join(re.sub("[│╭╮╰╯─]", " ", text).split())


def test_sim_bad_set_key_is_a_usage_error(tmp_path):
    r = invoke("sim", "--set", "ball.frction=0.2", "-o", str(tmp_path / "x.mcap"))
    assert r.exit_code == 2
    assert (
        "Invalid value for '--set': unknown setting 'ball.frction' (did you mean ball.friction?)"
    ) in _flat(r.stderr)
    assert not (tmp_path / "x.mcap").exists()


@pytest.mark.parametrize(
    ("arg", "message"),
    [
        ("ball.friction=fast", "setting 'ball.friction' expects float, got 'fast'"),
        ("shoot.max_steps=2.5", "setting 'shoot.max_steps' expects int, got '2.5'"),
        ("ball.friction", "a setting override is key=value"),
        ("ball.radius=-1", "setting ball.radius must be > 0"),
    ],
)
def test_sim_bad_set_values(tmp_path, arg, message):
    r = invoke("sim", "--set", arg, "-o", str(tmp_path / "x.parquet"))
    assert r.exit_code == 2
    assert f"'--set': {message}" in _flat(r.stderr)


def test_sim_bad_opponent_and_task(tmp_path):
    r = invoke("sim", "--opponent", "sleepy", "-o", str(tmp_path / "x.parquet"))
    assert r.exit_code == 2
    assert "'--opponent': unknown opponent strategy 'sleepy'" in _flat(r.stderr)
    r = invoke("sim", "--task", "dribble", "-o", str(tmp_path / "x.parquet"))
    assert r.exit_code == 2 and "'--task': unknown task 'dribble'" in _flat(r.stderr)


def test_sim_help():
    r = invoke("sim", "--help")
    assert r.exit_code == 0 and "--set" in r.stdout

"""`cvatool sim` through typer's CliRunner."""

from __future__ import annotations

import io as stdio

import pandas as pd
import pytest
from typer.testing import CliRunner

from cvatool import io
from cvatool.cli import app


@pytest.fixture(autouse=True)
def _no_tty(monkeypatch):
    monkeypatch.setenv("TTY_COMPATIBLE", "0")


def invoke(*args):
    return CliRunner().invoke(app, list(args))


def test_sim_writes_an_mcap_log(tmp_path):
    out = tmp_path / "log.mcap"
    r = invoke("sim", "--task", "explore", "--opponent", "random", "--episodes", "2",
               "--steps", "50", "--seed", "0", "-o", str(out))
    assert r.exit_code == 0, r.stderr
    assert r.stdout == ""
    log = io.read_log(out)
    assert len(log.table) == 100 and log.metadata["cvatool.sim.opponent"] == "random"


def test_sim_set_and_parquet_on_stdout():
    r = invoke("sim", "--task", "shoot", "--policy", "scripted", "--steps", "20",
               "--set", "ball.friction=0.2", "--set", "camera.noise_px=0", "-o", "-")
    assert r.exit_code == 0, r.stderr
    table = pd.read_parquet(stdio.BytesIO(r.stdout_bytes))
    assert len(table) <= 20 and "y.agent.m1x" not in table


def test_sim_bad_set_key_is_one_error_line(tmp_path):
    r = invoke("sim", "--set", "ball.frction=0.2", "-o", str(tmp_path / "x.mcap"))
    assert r.exit_code == 1
    assert r.stderr.startswith("cvatool: error: unknown setting 'ball.frction' "
                               "(did you mean ball.friction?)")
    assert r.stderr.count("\n") == 1
    assert not (tmp_path / "x.mcap").exists()


@pytest.mark.parametrize(("arg", "message"), [
    ("ball.friction=fast", "setting 'ball.friction' expects float, got 'fast'"),
    ("shoot.max_steps=2.5", "setting 'shoot.max_steps' expects int, got '2.5'"),
    ("ball.friction", "--set expects key=value"),
    ("ball.radius=-1", "setting ball.radius must be > 0"),
])
def test_sim_bad_set_values(tmp_path, arg, message):
    r = invoke("sim", "--set", arg, "-o", str(tmp_path / "x.parquet"))
    assert r.exit_code == 1
    assert message in r.stderr


def test_sim_bad_opponent_and_task(tmp_path):
    r = invoke("sim", "--opponent", "sleepy", "-o", str(tmp_path / "x.parquet"))
    assert r.exit_code == 1 and "unknown opponent strategy 'sleepy'" in r.stderr
    r = invoke("sim", "--task", "dribble", "-o", str(tmp_path / "x.parquet"))
    assert r.exit_code == 1 and "unknown task 'dribble'" in r.stderr


def test_sim_help():
    r = invoke("sim", "--help")
    assert r.exit_code == 0 and "--set" in r.stdout

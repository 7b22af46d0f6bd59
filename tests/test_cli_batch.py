"""Batch use from the shell: many logs, globs, JSON lines, pipelines."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from cvatool.cli import app


@pytest.fixture(scope="module")
def sim_logs(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    folder = tmp_path_factory.mktemp("runs")
    runner = CliRunner()
    paths = []
    for seed, ext in [(0, "mcap"), (1, "parquet")]:
        path = folder / f"run{seed}.{ext}"
        res = runner.invoke(
            app, ["sim", "--task", "explore", "--opponent", "stationary", "--episodes", "1",
                  "--steps", "3000", "--seed", str(seed), "-o", str(path)],
        )  # fmt: skip
        assert res.exit_code == 0, res.stderr
        paths.append(path)
    return paths


def test_inspect_many_logs_by_glob_one_json_line_each(sim_logs: list[Path]) -> None:
    folder = sim_logs[0].parent
    bad = folder / "zz_bad.parquet"
    bad.write_bytes(b"not a log")
    try:
        res = CliRunner().invoke(app, ["inspect", str(folder / "*"), "--json", "--jobs", "2"])
    finally:
        bad.unlink()
    assert res.exit_code == 1
    lines = [json.loads(line) for line in res.stdout.splitlines()]
    assert [d["log"] for d in lines] == [str(p) for p in sorted(sim_logs)] + [str(bad)]
    assert lines[0]["steps"] == 3000 and "error" in lines[-1]
    assert res.stderr.count("cvatool: error:") == 1


def test_classify_several_logs_gives_one_line_per_log_and_agent(sim_logs: list[Path]) -> None:
    res = CliRunner().invoke(app, ["classify", *map(str, sim_logs), "--json"])
    lines = [json.loads(line) for line in res.stdout.splitlines()]
    rows = [r for r in lines if "error" not in r]
    assert {r["log"] for r in rows} == {str(p) for p in sim_logs}
    assert {r["agent"] for r in rows} <= {"ball", "goal", "line", "agent"}
    assert all(r["class"] in ("stationary", "passive", "active") for r in rows)
    # Agents with too few windows in these short logs get an error line each, not a crash.
    errors = [r for r in lines if "error" in r]
    assert res.exit_code == (1 if errors else 0)
    assert res.stderr.count("cvatool: error:") == len(errors)


def test_sim_to_stdout_piped_into_identify_from_stdin(tmp_path: Path) -> None:
    """`cvatool sim ... -o - | cvatool identify - --json` in a real shell pipeline."""
    cmd = [sys.executable, "-m", "cvatool"]
    sim = subprocess.Popen(
        [*cmd, "sim", "--task", "explore", "--opponent", "stationary", "--episodes", "5",
         "--steps", "1000", "--seed", "3", "-o", "-"],
        stdout=subprocess.PIPE,
    )  # fmt: skip
    ident = subprocess.run(
        [*cmd, "identify", "-", "--agent", "ball", "--json"],
        stdin=sim.stdout, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert sim.wait(timeout=300) == 0
    assert ident.returncode == 0, ident.stderr
    (line,) = ident.stdout.splitlines()
    doc = json.loads(line)
    assert doc["log"] == "-" and doc["agent"] == "ball" and doc["n"] >= 1


def test_ctrl_c_exits_130_with_one_line_and_no_partial_files(tmp_path: Path) -> None:
    import signal
    import time

    import numpy as np
    import pandas as pd

    from cvatool import io
    from cvatool.contract import Log

    rng = np.random.default_rng(0)
    rows = 200_000
    table = pd.DataFrame(
        {"u.a": rng.normal(size=rows), **{f"y.obj.f{j}": rng.normal(size=rows) for j in range(4)}}
    )
    log = tmp_path / "big.parquet"
    io.write_log(Log(table=table, metadata={}), log)
    out = tmp_path / "models"
    # The default SIGINT disposition in the child even when the suite itself runs with
    # SIGINT ignored (a background job): Python then turns Ctrl-C into KeyboardInterrupt.
    proc = subprocess.Popen(
        [sys.executable, "-m", "cvatool", "identify", *[str(log)] * 30, "-o", str(out),
         "--jobs", "2", "--procedure", "aic"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )  # fmt: skip
    # Interrupt once the batch is under way (the first model is written), not after a fixed
    # sleep: on a loaded machine the process may still be importing after any fixed delay.
    deadline = time.monotonic() + 120
    while not any(out.rglob("*.json")) and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert proc.poll() is None, "the batch finished before the interrupt: make it bigger"
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=120) == 130
    assert proc.stderr is not None and proc.stderr.read() == "cvatool: error: interrupted\n"
    leftovers = [p.name for p in tmp_path.rglob("*") if p.name.endswith(".tmp")]
    assert leftovers == []
    for model in out.rglob("*.json"):
        json.loads(model.read_text())  # every file that exists is complete

"""Summaries, logs on standard output (never a terminal), and bad option values as usage errors."""

from __future__ import annotations

import json
import os
import re
import select
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from cvatool import io
from cvatool.cli import app


def invoke(*args: str):
    return CliRunner().invoke(app, list(args))


def flat(text: str) -> str:
    """An error message with typer's box and line breaks taken out."""
    return " ".join(re.sub("[│╭╮╰╯─]", " ", text).split())


def test_sim_and_convert_summaries(tmp_path: Path) -> None:
    out = tmp_path / "s.parquet"
    r = invoke("sim", "--episodes", "3", "--steps", "40", "-o", str(out), "--json")
    assert r.exit_code == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["output"] == str(out) and doc["format"] == "parquet"
    assert doc["rows"] == 120 == len(io.read_log(out).table) and doc["episodes"] == 3
    assert doc["seconds"] > 0
    mcap = tmp_path / "s.mcap"
    r = invoke("sim", "--episodes", "3", "--steps", "40", "-o", str(mcap))
    assert r.exit_code == 0, r.stderr
    r = invoke("convert", str(mcap), str(tmp_path / "c.parquet"), "--json")
    assert r.exit_code == 0, r.stderr
    doc = json.loads(r.stdout)
    assert (doc["input"], doc["output"], doc["rows"], doc["episodes"]) == (
        str(mcap),
        str(tmp_path / "c.parquet"),
        120,
        3,
    )
    r = invoke("convert", str(mcap), str(tmp_path / "d.parquet"))
    assert re.fullmatch(
        rf"{re.escape(str(tmp_path))}/d\.parquet: 120 rows, 3 episodes "
        r"\(parquet\) in \d+\.\d\d s\n",
        r.stdout,
    )


@pytest.mark.parametrize("target", ["-", "/dev/stdout"])
def test_dev_stdout_works_like_dash_and_names_its_format(target: str) -> None:
    r = invoke("sim", "--steps", "30", "-o", target, "--to", "mcap")
    assert r.exit_code == 0, r.stderr
    assert r.stdout_bytes[:8] == b"\x89MCAP0\r\n"
    assert "standard output: 30 rows, 1 episode (mcap)" in r.stderr  # the data has stdout
    r = invoke("sim", "--steps", "30", "-o", target)
    assert r.stdout_bytes[:4] == b"PAR1"
    r = invoke("sim", "--steps", "30", "-o", target, "--json")
    assert r.exit_code == 2 and "--json" in r.stderr


def test_convert_to_standard_output_with_to(tmp_path: Path) -> None:
    src = tmp_path / "a.parquet"
    assert invoke("sim", "--steps", "25", "-o", str(src)).exit_code == 0
    r = invoke("convert", str(src), "/dev/stdout", "--to", "parquet")
    assert r.exit_code == 0, r.stderr
    out = tmp_path / "b.parquet"
    out.write_bytes(r.stdout_bytes)
    assert io.read_log(out).table.equals(io.read_log(src).table)
    # --to names the form whatever the extension
    r = invoke("convert", str(src), str(tmp_path / "c.log"), "--to", "parquet")
    assert r.exit_code == 0, r.stderr
    assert io.read_log(tmp_path / "c.log").table.equals(io.read_log(src).table)


def _console_script() -> str:
    script = Path(sys.executable).with_name("cvatool")
    if not script.exists():
        pytest.skip("the cvatool console script is not installed beside this interpreter")
    return str(script)


@pytest.mark.skipif(not hasattr(os, "openpty"), reason="needs a pseudo-terminal")
@pytest.mark.parametrize(
    "args", [["sim", "--steps", "10", "-o", "-"], ["sim", "--steps", "10", "-o", "/dev/stdout"]]
)
def test_binary_output_is_never_written_to_a_terminal(args: list[str]) -> None:
    primary, secondary = os.openpty()
    try:
        proc = subprocess.run(
            [_console_script(), *args],
            stdout=secondary,
            stderr=subprocess.PIPE,
            text=True,
            timeout=120,
            check=False,
        )
        os.close(secondary)
        secondary = -1
        written = b""
        while select.select([primary], [], [], 0.2)[0]:
            try:
                chunk = os.read(primary, 4096)
            except OSError:
                break
            if not chunk:
                break
            written += chunk
    finally:
        if secondary >= 0:
            os.close(secondary)
        os.close(primary)
    assert proc.returncode == 2
    assert "binary output would go to the terminal" in flat(proc.stderr)
    assert b"PAR1" not in written


@pytest.mark.parametrize(
    ("args", "flag"),
    [
        (["sim", "--task", "dribble", "-o", "x.parquet"], "--task"),
        (["sim", "--opponent", "sleepy", "-o", "x.parquet"], "--opponent"),
        (["sim", "--set", "dt=-1", "-o", "x.parquet"], "--set"),
        (["evaluate", "--policy", "scripted", "--task", "dribble", "--episodes", "2"], "--task"),
        (["reproduce", "learning", "--tasks", "shoot,dribble", "--episodes", "1"], "--tasks"),
        (["reproduce", "tables", "--set", "ball.radius=0", "--steps", "100"], "--set"),
    ],
)
def test_bad_option_values_are_usage_errors_naming_the_flag(
    tmp_path: Path, monkeypatch, args: list[str], flag: str
) -> None:
    monkeypatch.chdir(tmp_path)
    r = invoke(*args)
    assert r.exit_code == 2, r.output
    assert f"Invalid value for '{flag}'" in flat(r.stderr)
    assert "Traceback" not in r.output
    assert not list(tmp_path.iterdir())


def test_learn_config_values_name_their_flags(tmp_path: Path) -> None:
    r = invoke(
        "learn",
        "--task",
        "shoot",
        "--state",
        "current",
        "--offline",
        "--gamma",
        "2",
        str(tmp_path / "x.parquet"),
    )
    assert r.exit_code == 2 and "Invalid value for '--gamma'" in flat(r.stderr)


@pytest.mark.parametrize(
    ("flag", "value", "shown"),
    [
        ("--support", "nan", "nan is not a number in [0, 1]"),
        ("--support", "1.5", "1.5 is not a number in [0, 1]"),
        ("--prior-visits", "nan", "nan is not a number in [0, inf]"),
        ("--prior-visits", "-1", "-1.0 is not a number in [0, inf]"),
        ("--gamma", "nan", "nan is not a number in (0, 1]"),
    ],
)
def test_learn_float_flags_say_what_is_wrong_with_the_value(
    tmp_path: Path, flag: str, value: str, shown: str
) -> None:
    # the library's range check, not typer's min=/max=, which checked first and
    # told nan it "should be less than or equal to 1"
    out = tmp_path / "x.parquet"
    r = invoke("learn", "--task", "shoot", "--state", "current", "--offline", flag, value, str(out))
    assert r.exit_code == 2, r.output
    assert f"Invalid value for '{flag}': {shown}" in flat(r.stderr)
    assert "Traceback" not in r.output
    assert not list(tmp_path.iterdir())

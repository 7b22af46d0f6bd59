"""Help, version and shell completion, in the conventions of click-based tools."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from importlib.metadata import version
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from cvatool.cli import app

runner = CliRunner()


def all_commands() -> list[list[str]]:
    """Every command path: [], ["inspect"], ["reproduce", "tables"], ..."""
    out: list[list[str]] = [[]]

    def walk(prefix: list[str], group) -> None:
        for name, command in group.commands.items():
            out.append([*prefix, name])
            if hasattr(command, "commands"):
                walk([*prefix, name], command)

    walk([], typer.main.get_command(app))
    return out


@pytest.mark.parametrize("path", all_commands(), ids=lambda p: " ".join(p) or "cvatool")
def test_help_has_no_type_placeholders(path: list[str]) -> None:
    r = runner.invoke(app, [*path, "--help"])
    assert r.exit_code == 0, r.stderr
    text = r.stdout
    # typer's rich help would print <bool>, <str>, <int range>, <list[str]>, {LOG...}...
    assert not re.search(r"<(bool|str|int|float|list|path|int range|float range)[^>]*>", text)
    assert "{" not in text.split("\n\n")[1]  # the usage line
    if path:
        usage = next(line for line in text.splitlines() if "Usage:" in line)
        assert usage.split()[:2] == ["Usage:", "cvatool"]


def test_flags_show_no_value_and_choices_are_listed() -> None:
    text = runner.invoke(app, ["identify", "--help"]).stdout
    assert re.search(r"--json +Same as --format json", text)
    assert "[paper|aic]" in text and "INTEGER" in text
    assert "Usage: cvatool identify [OPTIONS] LOG..." in text


@pytest.mark.parametrize("flag", ["--version", "-V"])
def test_version(flag: str) -> None:
    r = runner.invoke(app, [flag])
    assert r.exit_code == 0 and r.stdout == f"cvatool {version('cvatool')}\n"


def console_script() -> Path:
    script = Path(sys.executable).with_name("cvatool")
    if not script.exists():
        pytest.skip("the cvatool console script is not installed beside this interpreter")
    return script


def complete(words: str) -> list[str]:
    """What bash completion offers for ``words`` (the last one being completed)."""
    env = {
        **os.environ,
        "_CVATOOL_COMPLETE": "complete_bash",
        "COMP_WORDS": words,
        "COMP_CWORD": str(len(words.split()) - (0 if words.endswith(" ") else 1)),
    }
    out = subprocess.run(
        [str(console_script())], env=env, capture_output=True, text=True, check=True, timeout=60
    )
    return out.stdout.split()


def test_completion_of_commands_options_and_values() -> None:
    assert complete("cvatool ins") == ["inspect"]
    assert "--format" in complete("cvatool inspect --fo")
    # values come from the library's own lists (each call imports the simulator)
    assert complete("cvatool sim --task ") == ["explore", "shoot", "pass"]
    assert "ball.friction" in complete("cvatool sim --set ball.f")


def test_show_and_install_completion_are_offered() -> None:
    text = runner.invoke(app, ["--help"]).stdout
    assert "--install-completion" in text and "--show-completion" in text
    # typer detects the user's shell; the test names it (typer's switch for that)
    env = {**os.environ, "_TYPER_COMPLETE_TEST_DISABLE_SHELL_DETECTION": "1"}
    out = subprocess.run(
        [str(console_script()), "--show-completion", "bash"],
        env=env,
        capture_output=True,
        text=True,
        check=True,
        timeout=60,
    )
    assert "_cvatool_completion" in out.stdout and "complete " in out.stdout

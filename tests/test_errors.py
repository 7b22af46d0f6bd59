"""The error contract: every class under CvatoolError, OptionError as a usage error, no flags."""

from __future__ import annotations

import ast
import importlib
import inspect
import pickle
import pkgutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

import cvatool
from cvatool import errors
from cvatool.cli import app
from cvatool.cli._app import OPTION_FLAGS

PACKAGE = Path(cvatool.__file__).parent
LIBRARY_ONLY = {
    "agent_class",
    "prototype",
    "points",
    "chunks",
    "options",
    "action_inputs",
    "inputs",
    "schema",
    "weights",
    "trace_length",
    "theta",
}
"""OptionError names no command can reach (their values never come from a flag)."""


def _modules() -> list[str]:
    names = []
    for info in pkgutil.walk_packages([str(PACKAGE)], prefix="cvatool."):
        if info.name.endswith("__main__") or info.name == "cvatool.sim.gym":
            continue
        names.append(info.name)
    return names


def _raises(path: Path) -> list[ast.Raise]:
    return [n for n in ast.walk(ast.parse(path.read_text())) if isinstance(n, ast.Raise)]


def test_every_error_class_is_in_errors_and_under_cvatool_error() -> None:
    for name in _modules():
        module = importlib.import_module(name)
        for _, cls in inspect.getmembers(module, inspect.isclass):
            if not issubclass(cls, BaseException) or not cls.__module__.startswith("cvatool"):
                continue
            if cls.__name__.startswith("_"):  # private control flow, never escapes its module
                continue
            assert cls.__module__ == "cvatool.errors", f"{cls.__qualname__} is in {cls.__module__}"
    for _, cls in inspect.getmembers(errors, inspect.isclass):
        if issubclass(cls, BaseException):
            assert issubclass(cls, errors.CvatoolError), cls


@pytest.mark.parametrize(
    "err",
    [
        errors.LogError("x.mcap", "cut"),
        errors.ModelError("m.json", "bad"),
        errors.IdentificationError("ball", "constant"),
        errors.OptionError("task", "x", ("a", "b")),
        errors.SingularCovarianceError("R", 1, 2),
        errors.PrototypeError("p.csv", "empty"),
    ],
)
def test_errors_survive_pickling(err: errors.CvatoolError) -> None:
    # Process pools and Dask send errors between processes.
    back = pickle.loads(pickle.dumps(err))
    assert type(back) is type(err) and str(back) == str(err)


def test_library_messages_name_no_flags() -> None:
    for path in PACKAGE.rglob("*.py"):
        if "cli" in path.relative_to(PACKAGE).parts or path.name == "sample_data.py":
            continue
        for node in _raises(path):
            for const in ast.walk(node):
                if isinstance(const, ast.Constant) and isinstance(const.value, str):
                    assert " --" not in f" {const.value}", f"{path}:{node.lineno}: {const.value!r}"


def test_every_option_name_raised_has_a_flag() -> None:
    names = set()
    for path in PACKAGE.rglob("*.py"):
        for node in _raises(path):
            call = node.exc
            if (
                isinstance(call, ast.Call)
                and getattr(call.func, "id", None) == "OptionError"
                and call.args
                and isinstance(call.args[0], ast.Constant)
            ):
                names.add(call.args[0].value)
    assert names, "no OptionError found: the scan is broken"
    assert names - LIBRARY_ONLY <= set(OPTION_FLAGS), names - LIBRARY_ONLY - set(OPTION_FLAGS)


def test_an_option_error_is_a_usage_error_naming_the_flag(tmp_path: Path) -> None:
    res = CliRunner().invoke(
        app,
        [
            "learn",
            "--task",
            "shoot",
            "--models",
            str(tmp_path),
            "--agents",
            "cat",
            "-o",
            str(tmp_path / "q.parquet"),
        ],
    )
    assert res.exit_code == 2
    assert "Invalid value for '--agents': agents ['cat'] are not in task 'shoot'" in res.stderr
    assert "Traceback" not in res.output
    assert not (tmp_path / "q.parquet").exists()

"""The typer application, its global options and the error boundary.

Only ``cvatool.cli`` imports typer and rich.  A command parses its arguments,
calls the library, renders the result, and lets :func:`reported_errors` map a
:class:`~cvatool.errors.CvatoolError` to one stderr line and exit code 1, and
an :class:`~cvatool.errors.OptionError` to a usage error (exit code 2) that
names the flag of the option (:data:`OPTION_FLAGS`).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING

import typer

from ..errors import CvatoolError, OptionError, UnmappedLogError
from ._help import CvatoolGroup

if TYPE_CHECKING:
    from rich.console import Console

app = typer.Typer(
    name="cvatool",
    help=(
        "Identify the agents in robot logs with Canonical Variate Analysis (CVA + AIC), "
        "classify them in the space (n/p, l), and learn behaviours on the identified state."
    ),
    no_args_is_help=True,
    cls=CvatoolGroup,
    pretty_exceptions_enable=False,
)

_state = {"debug": False}

OPTION_FLAGS: dict[str, str] = {
    "agents": "--agents",
    "alpha": "--alpha",
    "alpha_floor": "--alpha-floor",
    "alpha_power": "--alpha-power",
    "bins": "--bins",
    "chunk_rows": "--chunk-rows",
    "dataset_id": "--id",
    "dims": "--dims",
    "episodes": "--episodes",
    "epsilon_end": "--epsilon-end",
    "executor": "--executor",
    "fallback": "--fallback",
    "format": "--to",
    "foxglove": "--foxglove",
    "future_inputs": "--future-inputs",
    "gamma": "--gamma",
    "interrupted": "--interrupted",
    "k": "--k",
    "l": "--l",
    "l_max": "--l-max",
    "l_rule": "--l-rule",
    "max_hold": "--max-hold",
    "min_count": "--min-count",
    "min_hold": "--min-hold",
    "n_step": "--n-step",
    "models": "--models",
    "n": "--n",
    "num_envs": "--num-envs",
    "opponent": "--opponent",
    "overrides": "--set",
    "plot_path": "--plot-file",
    "policy": "--policy",
    "pessimism": "--pessimism",
    "plan_every": "--plan-every",
    "prior_visits": "--prior-visits",
    "procedure": "--procedure",
    "prototypes": "--prototypes",
    "render": "--render",
    "render_mode": "--render-mode",
    "replicates": "--bootstrap",
    "scale": "--scale",
    "seed": "--seed",
    "state": "--state",
    "steps": "--steps",
    "support": "--support",
    "sweep_budget": "--sweep-budget",
    "task": "--task",
    "tasks": "--tasks",
    "threshold": "--threshold",
    "tol": "--tol",
    "trace_lambda": "--trace-lambda",
    "windows": "--windows",
}
"""The one table from the library's option names (:class:`OptionError`'s ``name``) to flags."""


def usage_error(err: OptionError) -> typer.BadParameter:
    """The usage error (exit code 2) of an :class:`OptionError`, naming its flag."""
    flag = OPTION_FLAGS.get(err.name, err.name)
    return typer.BadParameter(err.problem, param_hint=f"'{flag}'")


def stdout_console() -> Console:
    """A console for results (stdout); rich is imported when output is rendered."""
    from rich.console import Console

    return Console(highlight=False)


def stderr_console() -> Console:
    """A console for progress, warnings and errors (stderr)."""
    from rich.console import Console

    return Console(stderr=True, highlight=False)


def debug_enabled() -> bool:
    """Whether ``--debug`` (or ``CVATOOL_DEBUG=1``) asks for tracebacks."""
    return _state["debug"] or os.environ.get("CVATOOL_DEBUG") == "1"


def error_line(message: str, trace: str | None = None) -> None:
    """Print ``cvatool: error: <message>`` as one line on stderr.

    With ``--debug`` the error's ``trace`` (a traceback as text, kept by the
    batch runner for each failed item) is printed first.
    """
    if trace and debug_enabled():
        sys.stderr.write(trace)
    text = " ".join(str(message).split())
    sys.stderr.write(f"cvatool: error: {text}\n")
    sys.stderr.flush()


def warning_line(message: str) -> None:
    """Print ``cvatool: warning: <message>`` as one line on stderr."""
    text = " ".join(str(message).split())
    sys.stderr.write(f"cvatool: warning: {text}\n")
    sys.stderr.flush()


def unmapped_hint(path: str) -> str:
    """What to add to the error of a foreign log read without a mapping: the flags to give."""
    return f"; give --map COLUMN=TOPIC:FIELD (list the fields: cvatool inspect --fields {path})"


def outcome_error(item: str, error: str | None, error_type: str | None) -> str:
    """One failed item's message, with the flags to give when a foreign log had no mapping."""
    message = error or f"{item}: failed"
    return message + (unmapped_hint(item) if error_type == "UnmappedLogError" else "")


@contextmanager
def reported_errors() -> Iterator[None]:
    """Turn a ``CvatoolError`` into one stderr line and exit 1 (traceback with ``--debug``).

    An ``OptionError`` becomes a usage error (exit 2) naming the option's flag.
    Ctrl-C passes through: :func:`cvatool.cli._main.main` reports it (exit 130).
    """
    try:
        yield
    except OptionError as err:
        if debug_enabled():
            raise
        raise usage_error(err) from None
    except CvatoolError as err:
        if debug_enabled():
            raise
        hint = unmapped_hint(err.path) if isinstance(err, UnmappedLogError) else ""
        error_line(str(err) + hint)
        raise typer.Exit(1) from None


def _print_version(value: bool) -> None:
    if value:
        from importlib.metadata import version

        typer.echo(f"cvatool {version('cvatool')}")
        raise typer.Exit()


@app.callback()
def _main(
    debug: bool = typer.Option(
        False, "--debug", help="Show tracebacks instead of one-line errors."
    ),
    version: bool = typer.Option(
        False,
        "--version",
        "-V",
        is_eager=True,
        callback=_print_version,
        help="Print the version and exit.",
    ),
) -> None:
    """Identify, classify and learn from robot logs (Uchibe, Asada & Hosoda, CVA + AIC)."""
    _state["debug"] = debug

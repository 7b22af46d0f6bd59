"""cvatool's command line: ``cvatool <command> ...``.

Each command lives in its own module of this package and registers itself on
:data:`app`.  Importing this package is light: :data:`app` is built (typer
and every command module imported) on first use, and :func:`main`, the
console script, installs the Ctrl-C handling before it imports them
(:mod:`cvatool.cli._main`), so an interrupt during start-up ends with exit
code 130 and one line, like any other.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ._main import main

if TYPE_CHECKING:
    import typer

    app: typer.Typer

__all__ = ["app", "main"]


def __getattr__(name: str) -> Any:
    """``app``: the typer application with every command registered."""
    if name == "app":
        from . import _commands  # noqa: F401  (registers every command on app)
        from ._app import app

        return app
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

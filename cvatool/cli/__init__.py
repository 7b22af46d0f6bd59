"""cvatool's command line: ``cvatool <command> ...``.

Each command lives in its own module of this package and registers itself on
:data:`app`; this module only imports them and provides :func:`main`.
"""

from __future__ import annotations

import os
import sys

from . import _commands  # noqa: F401  (registers every command on app)
from ._app import app, error_line

__all__ = ["app", "main"]


def main() -> None:
    """Console-script entry point: run the app, exit 130 on Ctrl-C, quietly on a closed pipe."""
    try:
        app()
    except KeyboardInterrupt:
        error_line("interrupted")
        sys.exit(130)
    except BrokenPipeError:
        # `cvatool ... | head`: stdout closed early; end quietly.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        sys.exit(1)

"""A fresh Python child for the tests that check what a library call does in a process of its own.

The child ends as ``cvatool``'s console script does (``cvatool.cli._main._exit_now``):
streams flushed, then ``os._exit``, without the interpreter's shutdown.  In
that shutdown Arrow's native threads are sometimes torn down alive, and the
process aborts after its work is done ("terminate called without an active
exception", apache/arrow#34314): seen once in a CI-style run of
``test_reading_an_mcap_log_loads_no_pandas`` beside another suite.  An
exception in the child's code still ends it with status 1 and a traceback.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

END = "\nimport os as _os, sys as _sys\n_sys.stdout.flush()\n_sys.stderr.flush()\n_os._exit(0)\n"


def run_python(
    code: str, *args: str, cwd: Path | None = None, check: bool = False
) -> subprocess.CompletedProcess[str]:
    """Run ``code`` (then :data:`END`) with ``python -c``, ``args`` as its ``sys.argv[1:]``."""
    return subprocess.run(
        [sys.executable, "-c", code + END, *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        check=check,
    )

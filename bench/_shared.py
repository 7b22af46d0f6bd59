"""Where the benchmarks find the shared material (the same rule as tests/conftest.py).

``$CVATOOL_SHARED`` if set, else ``<repo>/../shared``; a benchmark that needs
it says so and skips its figure when it is absent.
"""

from __future__ import annotations

import os
from pathlib import Path

HINT = "set CVATOOL_SHARED, or put the shared folder beside the repository (../shared)"


def shared_dir() -> Path | None:
    """The shared folder, or None when it is absent."""
    env = os.environ.get("CVATOOL_SHARED")
    path = Path(env) if env else Path(__file__).resolve().parents[1].parent / "shared"
    return path if path.is_dir() else None

"""``python -m bench`` (``make bench``): run ``main()`` of each ``bench/bench_*.py``, by name.

A benchmark prints its figures; it never asserts on timing.  Add one by
dropping a ``bench_<name>.py`` with a ``main() -> None`` in this folder.
"""

from __future__ import annotations

import importlib
import sys
from pathlib import Path


def main() -> None:
    """Import each ``bench_*`` module of this folder and call its ``main()``."""
    folder = Path(__file__).resolve().parent
    failed = []
    for path in sorted(folder.glob("bench_*.py")):
        name = f"bench.{path.stem}"
        print(f"== {name}", flush=True)
        module = importlib.import_module(name)
        entry = getattr(module, "main", None)
        if not callable(entry):
            print(f"{name}: no main(); skipped", file=sys.stderr)
            continue
        try:
            entry()
        except Exception as err:  # one broken benchmark must not hide the others' figures
            print(f"{name}: failed: {type(err).__name__}: {err}", file=sys.stderr)
            failed.append(name)
    if failed:
        sys.exit(1)


if __name__ == "__main__":
    main()

"""Start-up: whole-process time of ``cvatool --help`` and ``cvatool --version``.

Target: under 0.3 s each, the whole process (interpreter start, imports,
help rendering), on an idle machine.  Beside them, measured in the same run,
the floor every Python program pays (``python -c pass``) and the command
line library alone (``python -c "import typer, rich"``).  Printed: the best
and the median of ``--repeats`` runs (default 15), wall and CPU time, and the
load average (the machine is shared: compare the ratios, and the CPU times,
when it is busy).  Never asserts time.

The programs run as installed programs do after their first start: with their
bytecode caches (``PYTHONDONTWRITEBYTECODE`` is dropped from the children's
environment, and one untimed run of each comes first), since compiling the
package's sources on every start would measure the environment, not cvatool.

Run: ``.venv/bin/python -m bench.bench_startup [--repeats N]``.
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

TARGET_S = 0.3


def cvatool_command() -> list[str]:
    """The console script beside this interpreter (what a user runs), else ``-m cvatool``."""
    script = Path(sys.executable).with_name("cvatool")
    if script.exists():
        return [str(script)]
    found = shutil.which("cvatool")
    return [found] if found else [sys.executable, "-m", "cvatool"]


def child_env() -> dict[str, str]:
    """This environment, with bytecode caching allowed (see the module docstring)."""
    return {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def timed(argv: list[str], repeats: int) -> tuple[float, float, float]:
    """Best and median wall time, and the median CPU time (user + sys), of ``argv``."""
    env = child_env()
    subprocess.run(
        argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True, env=env
    )  # warm-up: the bytecode caches are written
    walls, cpus = [], []
    for _ in range(repeats):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        subprocess.run(
            argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True, env=env
        )
        walls.append(time.perf_counter() - t0)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
    return min(walls), statistics.median(walls), statistics.median(cpus)


def main(argv: list[str] | None = None) -> None:
    """Print the start-up figures."""
    parser = argparse.ArgumentParser(prog="bench_startup", description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    args, _ = parser.parse_known_args(argv)  # tolerate other benches' flags
    tool = cvatool_command()
    cases = [
        ("python -c pass (floor)", [sys.executable, "-c", "pass"]),
        ("python -c 'import typer, rich'", [sys.executable, "-c", "import typer, rich.console"]),
        ("cvatool --version", [*tool, "--version"]),
        ("cvatool --help", [*tool, "--help"]),
        ("cvatool identify --help", [*tool, "identify", "--help"]),
    ]
    print(f"start-up bench: {' '.join(tool)}, best / median of {args.repeats} runs")
    print(f"  (load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores)")
    for name, cmd in cases:
        best, median, cpu = timed(cmd, args.repeats)
        mark = (
            ""
            if not name.startswith("cvatool")
            else ("  ok" if best < TARGET_S else f"  OVER the {TARGET_S} s target")
        )
        print(f"  {name:32s} {best:.3f} s / {median:.3f} s wall, {cpu:.3f} s CPU{mark}")
    print(f"  (load average {os.getloadavg()[0]:.2f} after)")


if __name__ == "__main__":
    main()

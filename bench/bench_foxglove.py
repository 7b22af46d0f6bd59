"""What the Foxglove topics cost a `cvatool sim -o log.mcap` (issue 13: at most +10 %).

The topics (``/camera/calibration``, ``/camera/annotations``, ``/scene``,
``/tf``, ``/tf_static``) are written by default into a sim MCAP;
``--no-foxglove`` leaves them out.  Each figure is a whole process (interpreter start, imports, the
simulation, the write), the two runs interleaved so that machine load hits
both alike; best of ``--repeats`` (default 3), wall time and CPU time (user +
sys of the child, every thread).  Two sizes:

* one ``explore`` episode of 200 000 steps: the fastest simulation (the scalar
  world), so the topics' largest share;
* 4 episodes of 25 000 steps: the batched world.

In process, per CPU second of this process (every thread): microseconds per
row of simulating, writing plain and writing with the topics, on a 20 000-row
log (the topics' fixed costs, their templates and first kernel calls, weigh
more there than in the 200 000-row whole process).

Run: ``.venv/bin/python -m bench.bench_foxglove [--repeats R] [--scale F]``
(``--scale 0.1`` for a quick look).
"""

from __future__ import annotations

import argparse
import io
import os
import resource
import subprocess
import tempfile
import time
from pathlib import Path

from bench.bench_startup import child_env, cvatool_command

TARGET = 1.10
"""The issue's limit: the default (with the topics) over ``--no-foxglove``."""


def _run(argv: list[str]) -> tuple[float, float]:
    """Wall and CPU seconds of one child process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(argv, check=True, env=child_env(), stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def whole_process(episodes: int, steps: int, repeats: int) -> dict[str, tuple[float, float]]:
    """Best (wall, CPU) of ``sim -o x.mcap`` with and without the topics, interleaved."""
    best = {"plain": (float("inf"),) * 2, "foxglove": (float("inf"),) * 2}
    with tempfile.TemporaryDirectory() as tmp:
        out = str(Path(tmp) / "x.mcap")
        base = [*cvatool_command(), "sim", "--episodes", str(episodes), "--steps", str(steps)]
        base += ["--seed", "0", "-o", out]
        _run([*cvatool_command(), "sim", "--steps", "5", "-o", out])  # warm-up: bytecode caches
        for _ in range(repeats):
            for name, extra in (("plain", ["--no-foxglove"]), ("foxglove", [])):
                wall, cpu = _run([*base, *extra])
                b = best[name]
                best[name] = (min(b[0], wall), min(b[1], cpu))
    return best


def in_process(steps: int = 20_000) -> dict[str, float]:
    """Microseconds per row (CPU, every thread): simulating, writing plain, with the topics."""
    from cvatool.io import mcap as mcap_io
    from cvatool.sim import run
    from cvatool.sim.foxglove_mcap import foxglove_channels

    clock = time.process_time
    t0 = clock()
    log = run("explore", None, episodes=1, steps=steps, seed=0)
    out = {"sim": clock() - t0}
    for _ in range(2):  # the second pass: caches warm
        for name, fox in (("write", False), ("foxglove", True)):
            t0 = clock()
            mcap_io.write(log, io.BytesIO(), extra_channels=foxglove_channels(log) if fox else ())
            out[name] = clock() - t0
    return {k: 1e6 * v / len(log.table) for k, v in out.items()}


def main(argv: list[str] | None = None) -> None:
    """Print the ratios of the default run over the run without the topics."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--scale", type=float, default=1.0, help="Fraction of the sizes.")
    args = parser.parse_args(argv)
    print(f"load average {os.getloadavg()[0]:.1f}")
    us = in_process(max(1000, int(20_000 * args.scale)))
    print(
        f"in process, one explore episode, us/row (CPU): simulate {us['sim']:.1f}, "
        f"write plain {us['write']:.1f}, with the topics {us['foxglove']:.1f}: "
        f"{(us['sim'] + us['foxglove']) / (us['sim'] + us['write']):.3f}x"
    )
    for episodes, steps in ((1, 200_000), (4, 25_000)):
        steps = max(100, int(steps * args.scale))
        r = whole_process(episodes, steps, args.repeats)
        (pw, pc), (fw, fc) = r["plain"], r["foxglove"]
        print(
            f"whole process `sim --episodes {episodes} --steps {steps} -o x.mcap` (default) "
            f"over `--no-foxglove`: wall {fw:.2f} / {pw:.2f} s = {fw / pw:.3f}x, "
            f"CPU {fc:.2f} / {pc:.2f} s = {fc / pc:.3f}x (target <= {TARGET:.2f}x)"
        )


if __name__ == "__main__":
    main()

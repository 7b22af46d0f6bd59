"""`cvatool sim` for one long episode, as a whole process: steps per second.

Target: >= 30 000 steps/s whole-process (interpreter start, imports,
simulation, the Parquet write) for one ``explore`` episode of ``--steps``
(default 200 000) with the default random opponent and explore policy.
Beside it, in the same run and at the same size: ``sim.run`` in process
(the same work without start-up), the former path (a ``VecSoccerEnv(1)``
stepped with the log built per step, ``run.SCALAR_SINGLE = False``), and
the environment alone (``SoccerEnv.step`` with precomputed actions, the
floor of the simulation).  Printed: the best of ``--repeats`` runs (default
2), and the load average (the machine is shared: compare the ratios).

Run: ``.venv/bin/python -m bench.bench_sim_cli [--steps N] [--repeats R]``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.bench_startup import child_env, cvatool_command

TARGET = 30_000


def whole_process(steps: int, repeats: int) -> float:
    """Best wall time of ``cvatool sim --steps N -o tmp.parquet``."""
    best = float("inf")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "sim.parquet"
        argv = [*cvatool_command(), "sim", "--steps", str(steps), "--seed", "0", "-o", str(out)]
        for _ in range(repeats):
            t0 = time.perf_counter()
            subprocess.run(argv, check=True, env=child_env(), stdout=subprocess.DEVNULL)
            best = min(best, time.perf_counter() - t0)
    return best


def in_process(steps: int, repeats: int, scalar: bool = True) -> float:
    """Best time of ``sim.run`` for one episode (``scalar`` False: the batched path)."""
    import cvatool.sim

    run_module = sys.modules["cvatool.sim.run"]
    best = float("inf")
    old = run_module.SCALAR_SINGLE
    run_module.SCALAR_SINGLE = scalar
    try:
        for _ in range(repeats):
            t0 = time.perf_counter()
            cvatool.sim.run("explore", None, episodes=1, steps=steps, seed=0)
            best = min(best, time.perf_counter() - t0)
    finally:
        run_module.SCALAR_SINGLE = old
    return best


def env_alone(steps: int) -> float:
    """Time of ``SoccerEnv.step`` alone over ``steps`` random actions (explore, random)."""
    from cvatool.sim import SoccerEnv

    env = SoccerEnv(task="explore", opponent="random", max_steps=10**9)
    env.reset(seed=0)
    actions = np.random.default_rng(1).integers(0, 7, steps).tolist()
    t0 = time.perf_counter()
    for a in actions:
        env.step(a)
    return time.perf_counter() - t0


def main(argv: list[str] | None = None) -> None:
    """Print the whole-process figure beside its in-process anchors."""
    parser = argparse.ArgumentParser(prog="bench_sim_cli", description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200_000)
    parser.add_argument("--repeats", type=int, default=2)
    args, _ = parser.parse_known_args(argv)
    n = args.steps
    print(
        f"cvatool sim, one explore episode of {n} steps (load average "
        f"{os.getloadavg()[0]:.2f} on {os.cpu_count()} cores)"
    )
    whole = whole_process(n, args.repeats)
    mark = "ok" if n / whole >= TARGET else f"UNDER the {TARGET:,} target"
    print(
        f"  whole process `cvatool sim --steps {n} -o x.parquet`: {whole:.2f} s, "
        f"{n / whole:,.0f} steps/s  {mark}"
    )
    inner = in_process(n, args.repeats)
    print(
        f"  in process, sim.run: {inner:.2f} s, {n / inner:,.0f} steps/s "
        f"(start-up and writing: {whole - inner:.2f} s)"
    )
    floor = env_alone(n)
    print(
        f"  SoccerEnv.step alone (the floor): {floor:.2f} s, {n / floor:,.0f} steps/s; "
        f"sim.run = {inner / floor:.2f}x the floor"
    )
    former = in_process(n, 1, scalar=False)
    print(
        f"  former path, VecSoccerEnv(1) with per-step rows, in process: {former:.2f} s, "
        f"{n / former:,.0f} steps/s; now {former / inner:.1f}x faster"
    )
    print(f"  (load average {os.getloadavg()[0]:.2f} after)")


if __name__ == "__main__":
    main()

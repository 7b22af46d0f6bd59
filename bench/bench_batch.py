"""Batch identification: 64 logs of 10^5 steps, --jobs 1 vs --jobs 2 vs a 2-worker Dask cluster.

Prints wall times and their ratios to ``--jobs 1`` measured in the same run.
The logs are a known 3-state system seen by two agents with the sim's kind of
gaps (features observed in runs, ~20 % of the time), written as Parquet once
into a temporary folder.

    python -m bench.bench_batch [--quick]
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

from cvatool import io
from cvatool.contract import Log


def make_log(rng: np.random.Generator, steps: int) -> Log:
    """A stable 3-state system with 2 inputs, two agents with runs of missing frames."""
    a = np.array([[0.9, 0.1, 0.0], [-0.1, 0.8, 0.1], [0.0, 0.0, 0.5]])
    b = rng.normal(size=(3, 2))
    u = rng.choice([-1.0, 0.0, 1.0], size=(steps, 2))
    x = np.zeros(3)
    xs = np.empty((steps, 3))
    w = rng.normal(scale=0.1, size=(steps, 3))
    for t in range(steps):
        xs[t] = x
        x = a @ x + b @ u[t] + w[t]
    cols: dict[str, np.ndarray] = {
        "episode": np.zeros(steps, np.int64),
        "u.v": u[:, 0],
        "u.phi": u[:, 1],
    }
    for agent, q in (("ball", 2), ("goal", 6)):
        c = rng.normal(size=(q, 3))
        y = xs @ c.T + rng.normal(scale=0.5, size=(steps, q)) + 100.0
        seen = np.repeat(rng.random(steps // 50) < 0.2, 50)
        y[~seen[:steps]] = np.nan
        for j in range(q):
            cols[f"y.{agent}.f{j}"] = y[:, j]
    return Log(table=pd.DataFrame(cols), metadata={"cvatool.contract": "1"})


def timed(args: list[str]) -> float:
    """Wall time of one cvatool command (output discarded; it must succeed)."""
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "cvatool", *args], check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def main(argv: list[str] | None = None) -> None:
    """Generate the logs, time the three ways of running them, print the ratios."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="16 logs of 2*10^4 steps")
    opts = parser.parse_args(argv)
    n_logs, steps = (16, 20_000) if opts.quick else (64, 100_000)
    folder = Path(tempfile.mkdtemp(prefix="cvatool-bench-batch-"))
    try:
        rng = np.random.default_rng(0)
        for i in range(n_logs):
            io.write_log(make_log(rng, steps), folder / f"run{i:03d}.parquet")
        logs = [str(p) for p in sorted(folder.glob("*.parquet"))]
        base = ["identify", *logs, "--json"]
        t1 = timed([*base, "--jobs", "1"])
        t2 = timed([*base, "--jobs", "2"])
        try:
            import dask.distributed  # noqa: F401

            td: float | None = timed([*base, "--executor", "dask", "--jobs", "2"])
        except ImportError:
            td = None
        print(f"batch identify: {n_logs} logs x {steps} steps, 2 agents each")
        print(f"  --jobs 1                 {t1:8.2f} s   1.00x")
        print(f"  --jobs 2                 {t2:8.2f} s   {t1 / t2:.2f}x faster than --jobs 1")
        if td is None:
            print("  dask: not installed (pip install 'cvatool[dask]')")
        else:
            print(
                f"  dask LocalCluster (2 w.) {td:8.2f} s   {t1 / td:.2f}x faster than --jobs 1"
                " (includes cluster start-up)"
            )
    finally:
        shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    main()

"""Peak memory of ``cvatool identify`` on a 10^7-step Parquet log.

Target: peak RSS <= 2x the in-memory size of the columns identify selects
(``episode``, 2 inputs, 6 outputs: float64/int64).  The log (a known 4-state
system with NaN runs) is written row group by row group, so the generator never
holds it whole; identify runs in a child of a fresh wrapper process, which reads its peak RSS
from ``getrusage(RUSAGE_CHILDREN)`` (:func:`bench.bench_io.child_peak_rss`).

    python -m bench.bench_identify_memory [--quick]
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from .bench_io import child_peak_rss

M, Q, GROUP = 2, 6, 1_000_000


def write_log(path: Path, steps: int, rng: np.random.Generator) -> int:
    """Write the log in row groups; return the selected columns' in-memory bytes."""
    a = np.diag([0.9, 0.7, -0.5, 0.3])
    b = rng.normal(size=(4, M))
    c = rng.normal(size=(Q, 4))
    names = ["episode", "u.v", "u.phi", *[f"y.obj.f{j}" for j in range(Q)]]
    schema = pa.schema(
        [pa.field("episode", pa.int64())] + [pa.field(n, pa.float64()) for n in names[1:]],
        metadata={"cvatool.contract": "1"},
    )
    x = np.zeros(4)
    with pq.ParquetWriter(path, schema, compression="zstd") as writer:
        for start in range(0, steps, GROUP):
            rows = min(GROUP, steps - start)
            u = rng.choice([-1.0, 0.0, 1.0], size=(rows, M))
            w = rng.normal(scale=0.1, size=(rows, 4))
            xs = np.empty((rows, 4))
            for t in range(rows):  # a scalar recursion; ~1 s per 10^6 rows
                xs[t] = x
                x = a @ x + b @ u[t] + w[t]
            y = xs @ c.T + rng.normal(scale=0.5, size=(rows, Q)) + 100.0
            y[rng.random(rows) < 0.001] = np.nan
            cols = [
                np.full(rows, start // (steps // 4 or 1), np.int64),
                u[:, 0],
                u[:, 1],
                *[y[:, j] for j in range(Q)],
            ]
            writer.write_table(pa.Table.from_arrays(cols, schema=schema))
    return steps * 8 * len(names)


def main(argv: list[str] | None = None) -> None:
    """Write the log, measure identify's peak RSS, print the ratio to the selected columns."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="10^6 steps instead of 10^7")
    opts = parser.parse_args(argv if argv is not None else [])
    steps = 1_000_000 if opts.quick else 10_000_000
    folder = Path(tempfile.mkdtemp(prefix="cvatool-bench-mem-"))
    try:
        log = folder / "big.parquet"
        size = write_log(log, steps, np.random.default_rng(0))
        # in a fresh wrapper: a child forked from this runner, after other benchmarks, would
        # count the runner's resident pages (and RUSAGE_CHILDREN their maximum) as its own
        peak, wall = child_peak_rss(["identify", str(log), "--json", "--jobs", "1"])
        print(f"identify, {steps:.0e} steps x (episode + {M} inputs + {Q} outputs) from Parquet")
        print(f"  selected columns in memory  {size / 2**20:9.1f} MiB")
        print(f"  peak RSS of identify        {peak / 2**20:9.1f} MiB   {wall:6.2f} s")
        print(f"  ratio                       {peak / size:9.3f}   (target <= 2)")
    finally:
        shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    main(sys.argv[1:])

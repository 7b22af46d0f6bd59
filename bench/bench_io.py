"""Log layer benchmark: peak memory of a streamed ``inspect``, and MCAP against Parquet.

1. ``cvatool inspect --json`` of a 10^7-row Parquet log with 10 columns
   (timestamp, episode, 2 inputs, 6 outputs), run in a child process: its peak
   RSS against the in-memory size of the columns it reads (all of them, and
   with ``--agent ball``).  Issue 2 asks for a ratio under 1.5.
2. MCAP against Parquet on a 10^6-step log from the simulator (explore task,
   random opponent: every column the simulator writes, ground truth included
   unless ``--no-truth``; 1000 episodes of 1000 steps), both measured in this
   one run (issue 12 asks for ratios within 3x):

   * reading into the table: ``io.read_log`` in this process, and the whole
     process ``cvatool convert LOG out.parquet`` (start-up, reading, the same
     Parquet write) for LOG = the MCAP and the Parquet file;
   * writing: ``io.write_log`` of the table in this process, and the whole
     process ``cvatool convert --no-foxglove log.parquet OUT`` for OUT =
     ``.mcap`` and ``.parquet`` (the log itself), then the same with the
     Foxglove topics ``convert`` rebuilds by default for a sim log.

   Each figure is the best of ``--repeats`` runs, MCAP's and Parquet's
   interleaved; the round trip is checked lossless.

It prints figures and never asserts.  ``python -m bench.bench_io --rows N
--steps M`` runs smaller sizes (``--rows 0`` skips part 1).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from cvatool import io
from cvatool.io.parquet import to_arrow

FLOATS = [
    "u.v",
    "u.phi",
    "y.ball.xc",
    "y.ball.yc",
    "y.goal.xl",
    "y.goal.xr",
    "y.line.xl",
    "y.line.yl",
]
BLOCK = 1_000_000


def _block(rng: np.random.Generator, start: int, rows: int) -> pa.Table:
    """Rows ``start..start+rows`` of a sim-like log: 10 episodes of 10 ms steps."""
    import pandas as pd

    from cvatool.contract import Log

    index = np.arange(start, start + rows, dtype=np.int64)
    table: dict[str, np.ndarray] = {"timestamp": index * 10_000_000, "episode": index // 1_000_000}
    for name in FLOATS:
        if name.startswith("u."):
            table[name] = rng.integers(-1, 2, rows).astype(np.float64)
        else:
            y = np.round(rng.normal(160.0, 50.0, rows), 1)
            y[rng.random(rows) < 0.2] = np.nan
            table[name] = y
    return to_arrow(Log(table=pd.DataFrame(table)))


def write_big(path: Path, rows: int, seed: int = 0) -> None:
    """Write the benchmark Parquet log block by block (bounded memory here too)."""
    rng = np.random.default_rng(seed)
    writer = None
    for start in range(0, rows, BLOCK):
        block = _block(rng, start, min(BLOCK, rows - start))
        if writer is None:
            writer = pq.ParquetWriter(path, block.schema, compression="zstd")
        writer.write_table(block)
    assert writer is not None
    writer.close()


def child_peak_rss(args: list[str]) -> tuple[int, float]:
    """Run ``python -m cvatool ARGS`` alone; return (its peak RSS in bytes, seconds)."""
    code = (
        "import resource, subprocess, sys\n"
        "r = subprocess.run(sys.argv[1:], stdout=subprocess.DEVNULL)\n"
        "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss, r.returncode)\n"
    )
    # A fresh wrapper per run, so that RUSAGE_CHILDREN holds this one inspect only.
    start = time.perf_counter()
    out = subprocess.run(
        [sys.executable, "-c", code, sys.executable, "-m", "cvatool", *args],
        capture_output=True,
        text=True,
        check=True,
        env={**os.environ, "TTY_COMPATIBLE": "0"},
    )
    seconds = time.perf_counter() - start
    kib, rc = out.stdout.split()
    if rc != "0":
        raise RuntimeError(f"cvatool {' '.join(args)} exited {rc}")
    return int(kib) * 1024, seconds


def bench_inspect(folder: Path, rows: int) -> None:
    path = folder / "big.parquet"
    t0 = time.perf_counter()
    write_big(path, rows)
    print(
        f"wrote {rows:,} rows x 10 columns: {path.stat().st_size / 1e6:.0f} MB on disk "
        f"in {time.perf_counter() - t0:.1f} s"
    )
    baseline, _ = child_peak_rss(["--help"])
    print(f"  `cvatool --help` peak RSS (interpreter + imports): {baseline / 2**20:.0f} MiB")
    for label, extra, ncols in [
        ("all 10 columns", [], 10),
        ("--agent ball", ["--agent", "ball"], 6),
    ]:
        # --agent ball reads timestamp, episode, u.v, u.phi, y.ball.xc, y.ball.yc
        size = rows * ncols * 8
        peak, seconds = child_peak_rss(["inspect", "--json", str(path), *extra])
        print(
            f"  inspect {label}: peak RSS {peak / 2**20:.0f} MiB, columns in memory "
            f"{size / 2**20:.0f} MiB, ratio {peak / size:.3f} (limit 1.5), {seconds:.1f} s"
        )
    path.unlink()


def _best(fn: Callable[[], object], repeats: int) -> float:
    """Best wall time of ``repeats`` calls (seconds)."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _pair(
    mcap: Callable[[], object], parquet: Callable[[], object], repeats: int
) -> tuple[float, float]:
    """Best wall times of the two, their runs interleaved (machine load hits both alike)."""
    best = [float("inf"), float("inf")]
    for _ in range(repeats):
        for k, fn in enumerate((mcap, parquet)):
            t0 = time.perf_counter()
            fn()
            best[k] = min(best[k], time.perf_counter() - t0)
    return best[0], best[1]


def _cli(args: list[str]) -> None:
    subprocess.run(
        [sys.executable, "-m", "cvatool", *args],
        check=True,
        stdout=subprocess.DEVNULL,
        env={**os.environ, "TTY_COMPATIBLE": "0"},
    )


def bench_mcap(folder: Path, steps: int, repeats: int, truth: bool = True) -> None:
    from cvatool.sim import run

    episodes = max(1, steps // 1000)
    t0 = time.perf_counter()
    log = run("explore", "random", episodes=episodes, steps=steps // episodes, seed=0, truth=truth)
    pq_path, mc_path = folder / "log.parquet", folder / "log.mcap"
    io.write_log(log, pq_path)
    io.write_log(log, mc_path)
    same = io.read_log(mc_path).table.equals(io.read_log(pq_path).table)
    rows, cols = log.table.shape
    print(
        f"MCAP vs Parquet, {rows:,} sim steps x {cols} columns "
        f"(made in {time.perf_counter() - t0:.1f} s; round trip lossless: {same}); "
        f"MCAP {mc_path.stat().st_size / 1e6:.0f} MB, Parquet {pq_path.stat().st_size / 1e6:.0f} MB"
    )
    out_pq, out_mc = folder / "out.parquet", folder / "out.mcap"
    figures = [
        (
            "read into the table, in-process (io.read_log)",
            *_pair(lambda: io.read_log(mc_path), lambda: io.read_log(pq_path), repeats),
        ),
        (
            "read, whole process (cvatool convert LOG out.parquet)",
            *_pair(
                lambda: _cli(["convert", str(mc_path), str(out_pq)]),
                lambda: _cli(["convert", str(pq_path), str(out_pq)]),
                repeats,
            ),
        ),
        (
            "write the table, in-process (io.write_log)",
            *_pair(lambda: io.write_log(log, out_mc), lambda: io.write_log(log, out_pq), repeats),
        ),
        (
            "write, whole process (convert --no-foxglove log.parquet OUT)",
            *_pair(
                lambda: _cli(["convert", "--no-foxglove", str(pq_path), str(out_mc)]),
                lambda: _cli(["convert", str(pq_path), str(out_pq)]),
                repeats,
            ),
        ),
        (
            "  the same with the Foxglove topics (convert's default)",
            *_pair(
                lambda: _cli(["convert", str(pq_path), str(out_mc)]),
                lambda: _cli(["convert", str(pq_path), str(out_pq)]),
                repeats,
            ),
        ),
    ]
    startup = _best(lambda: _cli(["--help"]), repeats)
    for what, mcap_s, parquet_s in figures:
        print(
            f"  {what:56s} MCAP {mcap_s:6.2f} s  Parquet {parquet_s:6.2f} s  "
            f"ratio {mcap_s / parquet_s:5.2f} (target <= 3)"
        )
    print(f"  (start-up alone, cvatool --help: {startup:.2f} s; best of {repeats})")


def main(argv: list[str] | None = None) -> None:
    """Run both measurements and print their figures."""
    parser = argparse.ArgumentParser(prog="python -m bench.bench_io", description=__doc__)
    parser.add_argument("--rows", type=int, default=10_000_000, help="rows of the inspect log")
    parser.add_argument("--steps", type=int, default=1_000_000, help="steps of the MCAP log")
    parser.add_argument("--repeats", type=int, default=3, help="runs per figure (best kept)")
    parser.add_argument(
        "--no-truth", action="store_true", help="leave out the simulator's truth.* and truncated"
    )
    args = parser.parse_args([] if argv is None else argv)
    with tempfile.TemporaryDirectory(prefix="cvatool-bench-io-") as tmp:
        if args.rows:
            bench_inspect(Path(tmp), args.rows)
        bench_mcap(Path(tmp), args.steps, args.repeats, truth=not args.no_truth)


if __name__ == "__main__":
    main(sys.argv[1:])

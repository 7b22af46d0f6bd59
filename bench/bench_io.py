"""Log layer benchmark: peak memory of a streamed ``inspect``, and conversion speed.

1. ``cvatool inspect --json`` of a 10^7-row Parquet log with 10 columns
   (timestamp, episode, 2 inputs, 6 outputs), run in a child process: its peak
   RSS against the in-memory size of the columns it reads (all of them, and
   with ``--agent ball``).  Issue 2 asks for a ratio under 1.5.
2. Parquet -> MCAP -> Parquet conversion of a 10^6-row log (same columns),
   with rows per second.

It prints figures and never asserts.  ``python -m bench.bench_io --rows N
--convert-rows M`` runs smaller sizes.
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


def bench_convert(folder: Path, rows: int) -> None:
    src, mid, dst = folder / "c.parquet", folder / "c.mcap", folder / "d.parquet"
    write_big(src, rows, seed=1)
    t0 = time.perf_counter()
    log = io.read_log(src)
    t1 = time.perf_counter()
    io.write_log(log, mid)
    t2 = time.perf_counter()
    back = io.read_log(mid)
    t3 = time.perf_counter()
    io.write_log(back, dst)
    t4 = time.perf_counter()
    same = back.table.equals(log.table)
    print(f"convert {rows:,} rows (10 columns, 4 channels/step): lossless={same}")
    for what, sec in [
        ("read Parquet", t1 - t0),
        ("write MCAP", t2 - t1),
        ("read MCAP", t3 - t2),
        ("write Parquet", t4 - t3),
    ]:
        print(f"  {what:14s} {sec:6.2f} s  ({rows / sec / 1e3:,.0f} k rows/s)")
    print(
        f"  Parquet -> MCAP -> Parquet total {t4 - t0:.1f} s; "
        f"MCAP {mid.stat().st_size / 1e6:.0f} MB, Parquet {src.stat().st_size / 1e6:.0f} MB"
    )


def main(argv: list[str] | None = None) -> None:
    """Run both measurements and print their figures."""
    parser = argparse.ArgumentParser(prog="python -m bench.bench_io", description=__doc__)
    parser.add_argument("--rows", type=int, default=10_000_000, help="rows of the inspect log")
    parser.add_argument("--convert-rows", type=int, default=1_000_000, help="rows to convert")
    args = parser.parse_args([] if argv is None else argv)
    with tempfile.TemporaryDirectory(prefix="cvatool-bench-io-") as tmp:
        bench_inspect(Path(tmp), args.rows)
        bench_convert(Path(tmp), args.convert_rows)


if __name__ == "__main__":
    main(sys.argv[1:])

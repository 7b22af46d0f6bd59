"""Benchmark of the whole l/n search: ratios measured in the same run.

N = 10^6 steps, m = 2 inputs in {-1, 0, 1}, q = 6 outputs, l_max = 6.  Printed:

- the floor: numpy computing ``Z^T Z`` once for the stacked window matrix
  ``Z`` (rows ``z(t)``, (l_max + k_max)(m + q) = 96 columns) of the same data,
  ``Z`` built beforehand and not timed;
- ours in process, from arrays: one streaming pass
  (:func:`cvatool.ident.cva.accumulate`) plus the search
  (:func:`cvatool.ident.procedure.search`), default options and the full AIC
  grid; target <= 2x the floor;
- ours in process, from the log: :func:`cvatool.jobs.pipeline.identify_path`
  on the same data written as a Parquet log (read, check, accumulate, search);
- ours as a whole process: ``cvatool identify LOG --procedure aic --json``
  (interpreter start, imports, reading, identification, output; after one
  untimed run, with bytecode caches, see ``bench/bench_startup.py``); target
  <= 3x the floor;
- SIPPY's CVA (``sippy_unipi.system_identification(..., "CVA", IC="AIC",
  SS_f=6)``, its own AIC order selection over n = 1..6 at one horizon 6) on
  the same N (about a minute), beside ours on the same N; target: ours >= 20x
  faster.  Nothing is extrapolated.

Never asserts time.  Run: ``.venv/bin/python -m bench.bench_identify [--quick]``
(``--quick``: N = 10^5).  The figures move with the machine's load (printed
before and after).  Ours runs BLAS in one thread (see
``cvatool/ident/accumulate.py``); the floor and SIPPY use numpy's default
threads.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import subprocess
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from scipy.signal import lfilter

from bench.bench_startup import child_env, cvatool_command
from cvatool import ident
from cvatool.ident import cva
from cvatool.ident.linalg import single_blas_thread


def simulate(
    steps: int, seed: int = 0, m: int = 2, q: int = 6, n: int = 4
) -> tuple[np.ndarray, np.ndarray]:
    """Innovation-form system with diagonal A (each state one first-order filter)."""
    rng = np.random.default_rng(seed)
    lam = np.linspace(0.5, 0.95, n)
    b, c, d = rng.normal(size=(n, m)), rng.normal(size=(q, n)), 0.3 * rng.normal(size=(q, m))
    k = 0.3 * rng.normal(size=(n, q))
    u = rng.integers(-1, 2, size=(steps, m)).astype(np.float64)
    e = 2.0 * rng.normal(size=(steps, q))  # log|R| > 0: the paper rule runs past l = 1
    drive = u @ b.T + e @ k.T
    x = np.column_stack([lfilter([0.0, 1.0], [1.0, -lam[i]], drive[:, i]) for i in range(n)])
    y = 100.0 + x @ c.T + u @ d.T + e  # pixel-like means
    return u, y


def best_of(fn: Callable[[], object], repeats: int) -> float:
    """Smallest wall time of ``repeats`` calls (the machine is shared)."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def ours(u: np.ndarray, y: np.ndarray, options: ident.SearchOptions) -> ident.Identification:
    """The whole search from arrays: one accumulation pass, then the search."""
    big_l, big_k = options.horizons()
    ep = np.zeros(len(y), np.int64)
    chunks = (
        (ep[i : i + 65536], u[i : i + 65536], y[i : i + 65536]) for i in range(0, len(y), 65536)
    )
    return ident.search(cva.accumulate(chunks, big_l, big_k), options)


def floor(u: np.ndarray, y: np.ndarray, l_max: int = 6, k_max: int = 6) -> Callable[[], object]:
    """``Z^T Z`` for the stacked window matrix ``Z`` (built here, outside the timing)."""
    x = np.ascontiguousarray(np.concatenate([u, y], axis=1))
    w = l_max + k_max
    z = (
        np.lib.stride_tricks.sliding_window_view(x, (w, x.shape[1]))[:, 0]
        .reshape(x.shape[0] - w + 1, -1)
        .copy()
    )
    return lambda: z.T @ z


def sippy(u: np.ndarray, y: np.ndarray) -> int:
    """SIPPY's CVA with its AIC order selection at horizon 6; returns its order."""
    from sippy_unipi import system_identification

    with contextlib.redirect_stdout(io.StringIO()):
        model = system_identification(y.T, u.T, "CVA", IC="AIC", SS_f=6, SS_orders=[1, 6])
    return int(model.n)


def write_log(u: np.ndarray, y: np.ndarray, path: Path) -> Path:
    """The arrays as a contract Parquet log: ``u.a``, ``u.b`` and the agent ``obj``'s 6 features."""
    import pandas as pd

    from cvatool import io as cio
    from cvatool.contract import Log

    cols = {"u.a": u[:, 0], "u.b": u[:, 1], **{f"y.obj.f{j}": y[:, j] for j in range(y.shape[1])}}
    cio.write_log(Log(pd.DataFrame(cols)), path)
    return path


def whole_process(path: Path) -> tuple[int, int]:
    """``cvatool identify LOG --procedure aic --json`` in a new process; the selected (l, n)."""
    import json

    out = subprocess.run(
        [*cvatool_command(), "identify", str(path), "--procedure", "aic", "--json"],
        capture_output=True,
        text=True,
        check=True,
        env=child_env(),
    )
    doc = json.loads(out.stdout.splitlines()[0])
    return int(doc["l"]), int(doc["n"])


def main(argv: list[str] | None = None) -> None:
    """Print the benchmark figures."""
    from cvatool.jobs.pipeline import identify_path

    parser = argparse.ArgumentParser(prog="bench_identify", description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="N = 10^5")
    parser.add_argument("--no-sippy", action="store_true", help="leave SIPPY out")
    args, _ = parser.parse_known_args(argv)  # tolerate other benches' flags
    steps, repeats = (100_000, 3) if args.quick else (1_000_000, 3)
    load0 = os.getloadavg()[0]
    u, y = simulate(steps)
    default = ident.SearchOptions()
    grid = ident.SearchOptions(procedure="aic")
    ep = np.zeros(steps, np.int64)
    zz = floor(u, y)
    t_floor = best_of(zz, repeats)
    with single_blas_thread():
        t_floor1 = best_of(zz, repeats)
    del zz
    t_acc = best_of(lambda: cva.accumulate([(ep, u, y)], 6, 6), repeats)
    t_default = best_of(lambda: ours(u, y, default), repeats)
    t_grid = best_of(lambda: ours(u, y, grid), repeats)
    a, g = ours(u, y, default), ours(u, y, grid)
    with tempfile.TemporaryDirectory(prefix="cvatool-bench-") as tmp:
        log = write_log(u, y, Path(tmp) / "big.parquet")
        t_path = best_of(lambda: identify_path(str(log), options=grid), repeats)
        lw, nw = whole_process(log)  # warm-up: the bytecode caches (bench_startup's docstring)
        t_whole = best_of(lambda: whole_process(log), repeats)
        size = log.stat().st_size / 1e6
    print(f"identify bench: N = {steps}, m = 2, q = 6, l_max = 6 (true order 4)")
    print(f"  (load average {load0:.2f} on {os.cpu_count()} cores; best of {repeats})")
    print(
        f"  floor: numpy Z^T Z once (96 columns):   {t_floor:.3f} s "
        f"(one BLAS thread, as ours runs: {t_floor1:.3f} s)"
    )
    print(
        f"  ours, the one accumulation pass:        {t_acc:.3f} s  "
        f"({t_acc / t_floor:.2f}x the floor)"
    )
    print(
        f"  ours, default search (paper, paired):   {t_default:.3f} s  "
        f"({t_default / t_floor:.2f}x)  -> l={a.l}, n={a.n}"
    )
    print(
        f"  ours, full AIC grid:                    {t_grid:.3f} s  "
        f"({t_grid / t_floor:.2f}x, target <= 2x)  -> l={g.l}, n={g.n}"
    )
    print(
        f"  ours in process, Parquet log ({size:.0f} MB): {t_path:.3f} s  ({t_path / t_floor:.2f}x)"
    )
    print(
        f"  whole process, cvatool identify --procedure aic: {t_whole:.3f} s  "
        f"({t_whole / t_floor:.2f}x the floor, target <= 3x)  -> l={lw}, n={nw}"
    )
    if not args.no_sippy:
        t0 = time.perf_counter()
        n_sippy = sippy(u, y)
        t_sippy = time.perf_counter() - t0
        print(
            f"  SIPPY CVA + AIC, horizon 6, the same N: {t_sippy:.1f} s -> n={n_sippy}; "
            f"ours {t_sippy / t_grid:.0f}x faster in process, {t_sippy / t_whole:.0f}x "
            "as a whole process (target >= 20x)"
        )
    print(f"  (load average {os.getloadavg()[0]:.2f} after)")


if __name__ == "__main__":
    main()

"""Benchmark of the whole l/n search: ratios measured in the same run.

N = 10^6 steps, m = 2 inputs in {-1, 0, 1}, q = 6 outputs, l_max = 6.  Printed:

- ours: one streaming pass (:func:`cvatool.ident.cva.accumulate`) plus the search
  (:func:`cvatool.ident.procedure.search`), default options and the full AIC grid;
- (a) the floor: numpy computing ``Z^T Z`` once for the stacked window matrix
  ``Z`` (rows ``z(t)``, (l_max + k_max)(m + q) = 96 columns) of the same data,
  ``Z`` built beforehand and not timed; target: ours <= 2x;
- (b) SIPPY's CVA (``sippy_unipi.system_identification(..., "CVA", IC="AIC",
  SS_f=6)``, its own AIC order selection over n = 1..6 at one horizon 6) on
  the first ``N_sippy`` steps (SIPPY holds several dense (f(m+q), N) arrays),
  compared with ours on the same steps and, scaled linearly to N, with ours
  on N; target: ours >= 20x faster.

Never asserts time.  Run: ``.venv/bin/python -m bench.bench_identify [--quick]``.
The figures move with the machine's load (printed).  Ours runs BLAS in one
thread (see ``cvatool/_accumulate.py``); the floor and SIPPY use numpy's
default threads.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import time
from collections.abc import Callable

import numpy as np
from scipy.signal import lfilter

from cvatool import ident
from cvatool.ident import cva


def simulate(steps: int, seed: int = 0, m: int = 2, q: int = 6, n: int = 4) -> tuple[
        np.ndarray, np.ndarray]:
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
    chunks = ((ep[i:i + 65536], u[i:i + 65536], y[i:i + 65536])
              for i in range(0, len(y), 65536))
    return ident.search(cva.accumulate(chunks, big_l, big_k), options)


def floor(u: np.ndarray, y: np.ndarray, l_max: int = 6, k_max: int = 6) -> Callable[[], object]:
    """``Z^T Z`` for the stacked window matrix ``Z`` (built here, outside the timing)."""
    x = np.ascontiguousarray(np.concatenate([u, y], axis=1))
    w = l_max + k_max
    z = np.lib.stride_tricks.sliding_window_view(x, (w, x.shape[1]))[:, 0].reshape(
        x.shape[0] - w + 1, -1).copy()
    return lambda: z.T @ z


def sippy(u: np.ndarray, y: np.ndarray) -> int:
    """SIPPY's CVA with its AIC order selection at horizon 6; returns its order."""
    from sippy_unipi import system_identification

    with contextlib.redirect_stdout(io.StringIO()):
        model = system_identification(y.T, u.T, "CVA", IC="AIC", SS_f=6, SS_orders=[1, 6])
    return int(model.n)


def main(argv: list[str] | None = None) -> None:
    """Print the benchmark figures."""
    parser = argparse.ArgumentParser(prog="bench_identify", description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="N = 10^5, SIPPY on 2*10^4")
    args, _ = parser.parse_known_args(argv)  # tolerate other benches' flags
    steps, steps_sippy, repeats = (100_000, 20_000, 3) if args.quick else (1_000_000, 100_000, 3)
    u, y = simulate(steps)
    default = ident.SearchOptions()
    grid = ident.SearchOptions(procedure="aic")
    ep = np.zeros(steps, np.int64)
    t_acc = best_of(lambda: cva.accumulate([(ep, u, y)], 6, 6), repeats)
    t_default = best_of(lambda: ours(u, y, default), repeats)
    t_grid = best_of(lambda: ours(u, y, grid), repeats)
    zz = floor(u, y)
    t_floor = best_of(zz, repeats)
    del zz
    a, g = ours(u, y, default), ours(u, y, grid)
    print(f"identify bench: N = {steps}, m = 2, q = 6, l_max = 6 (true order 4)")
    print(f"  (load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; best of {repeats})")
    print(f"  ours, the one accumulation pass:      {t_acc:.3f} s")
    print(f"  ours, default search (paper, paired): {t_default:.3f} s  -> l={a.l}, n={a.n}")
    print(f"  ours, full AIC grid:                  {t_grid:.3f} s  -> l={g.l}, n={g.n}")
    print(f"  (a) numpy Z^T Z once (96 columns):    {t_floor:.3f} s")
    print(f"      ratio ours/floor: default {t_default / t_floor:.2f}x, "
          f"grid {t_grid / t_floor:.2f}x (target <= 2x)")
    us, ys = u[:steps_sippy], y[:steps_sippy]
    t0 = time.perf_counter()
    n_sippy = sippy(us, ys)
    t_sippy = time.perf_counter() - t0
    t_small = best_of(lambda: ours(us, ys, grid), repeats)
    print(f"  (b) SIPPY CVA + AIC, horizon 6, N = {steps_sippy}: {t_sippy:.2f} s -> n={n_sippy}; "
          f"ours (full grid) on the same N: {t_small:.3f} s, speed-up {t_sippy / t_small:.0f}x")
    scaled = t_sippy * steps / steps_sippy
    print(f"      SIPPY scaled linearly to N = {steps}: {scaled:.1f} s; speed-up of our full grid "
          f"{scaled / t_grid:.0f}x, default {scaled / t_default:.0f}x (target >= 20x)")


if __name__ == "__main__":
    main()

"""The episode bootstrap: B resamples on per-episode sums against refitting B resampled logs.

On the sample log (``sample_data/explore_random.parquet``: 10 000 steps, 5
episodes, 4 agents), measured in the same run:

* one identification (``jobs.pipeline.identify_path``), the anchor;
* ``bootstrap_path`` with B = 200 (one pass, then 200 weighted sums and searches);
* the direct way for 20 replicates: build each resampled log by concatenating the
  episodes drawn and identify it (a full pass each, at the same size as the anchor);
* the whole process: ``cvatool classify LOG --bootstrap 200 --json`` beside
  ``cvatool classify LOG --json`` (start-up included).

Prints the times and the ratios; nothing is asserted.

    python -m bench.bench_bootstrap
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from cvatool import io
from cvatool.contract import Log
from cvatool.ident.agents import identify_log
from cvatool.jobs.pipeline import bootstrap_path, identify_path

LOG = Path(__file__).resolve().parent.parent / "sample_data" / "explore_random.parquet"


def best_of(func: object, repeat: int = 3) -> float:
    """Smallest wall time of ``repeat`` calls."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        func()  # type: ignore[operator]
        times.append(time.perf_counter() - start)
    return min(times)


def timed_cli(args: list[str]) -> float:
    """Wall time of one cvatool process (after one warm-up run)."""
    cmd = [sys.executable, "-m", "cvatool", *args]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    start = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def main() -> None:
    """Time the anchor, the bootstrap and the direct refits; print the ratios."""
    if not LOG.exists():
        print(f"{LOG}: missing (make sample-data); skipped")
        return
    b, direct = 200, 20
    t_one = best_of(lambda: identify_path(LOG))
    t_boot = best_of(lambda: bootstrap_path(LOG, replicates=b, seed=0), repeat=1)
    log = io.read_log(LOG)
    table = log.table
    ids = table["episode"].unique()
    rng = np.random.default_rng(0)

    def refits() -> None:
        for _ in range(direct):
            w = rng.multinomial(len(ids), np.full(len(ids), 1 / len(ids)))
            parts, k = [], 0
            for e, n in zip(ids, w, strict=True):
                for _ in range(n):
                    parts.append(table[table["episode"] == e].assign(episode=k))
                    k += 1
            identify_log(Log(pd.concat(parts, ignore_index=True), log.metadata))

    t_direct = best_of(refits, repeat=1) / direct
    per_rep = (t_boot - t_one) / b
    print(f"one identification (anchor):      {t_one * 1e3:8.1f} ms")
    print(
        f"bootstrap B={b}:                  {t_boot * 1e3:8.1f} ms "
        f"({t_boot / t_one:.1f}x the anchor)"
    )
    print(
        f"  per replicate:                  {per_rep * 1e3:8.2f} ms "
        f"({per_rep / t_one:.3f}x the anchor)"
    )
    print(
        f"direct refit of a resampled log:  {t_direct * 1e3:8.1f} ms per replicate "
        f"({t_direct / t_one:.2f}x the anchor; {t_direct / max(per_rep, 1e-9):.1f}x a "
        "bootstrap replicate)"
    )
    t_cli = timed_cli(["classify", str(LOG), "--json"])
    t_cli_b = timed_cli(["classify", str(LOG), "--bootstrap", str(b), "--json"])
    print(
        f"whole process: classify {t_cli:.2f} s, classify --bootstrap {b} {t_cli_b:.2f} s "
        f"({t_cli_b / t_cli:.1f}x)"
    )


if __name__ == "__main__":
    main()

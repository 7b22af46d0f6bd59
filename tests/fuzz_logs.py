"""Mutation fuzzing of every reading command (issue 17): ``make fuzz``.

The sample logs (``sample_data/``) and a model identified from one of them
are mutated ``--runs`` times with a seeded generator, each mutation one of:

- ``flip``: 1 to 64 random bits flipped;
- ``zero``: a random range (up to 4 KiB) set to zero bytes;
- ``cut``: the file truncated at a random byte;
- ``dup``: a random range (up to 4 KiB) duplicated in place.

Each mutated file goes through the commands that read its kind, as installed
programs run (a child process each): logs through ``inspect``, ``convert`` to
Parquet and MCAP, ``identify -o`` and ``predict``; models through ``predict``
and ``classify``.  Each run is counted as

- ``ok``: exit 0;
- ``clean error``: exit 1 or 2, the last stderr line ``cvatool: error: ...``
  naming the file, no traceback;
- ``traceback``: a Python traceback, a death by signal, any other exit code,
  or an error not in the one-line form;
- ``hang``: still running after ``--timeout`` seconds (then killed).

It prints the counts and exits 1 on any traceback or hang (their inputs are
kept in ``--keep`` for reproduction).  ``tests/test_fuzz.py`` runs a short
version in ``make test``.

    python tests/fuzz_logs.py --runs 300 --seed 0 --jobs 2
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import tempfile
from collections import Counter
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
SAMPLES = REPO / "sample_data"
CVATOOL = Path(sys.executable).with_name("cvatool")
ENTRY = [str(CVATOOL)] if CVATOOL.exists() else [sys.executable, "-m", "cvatool"]
KINDS = ("flip", "zero", "cut", "dup")
OUTCOMES = ("ok", "clean error", "traceback", "hang")


def mutate(data: bytes, rng: np.random.Generator, kind: str) -> bytes:
    """One seeded mutation of ``data`` (see the module's docstring)."""
    buf = bytearray(data)
    n = len(buf)
    if kind == "flip":
        for pos in rng.integers(0, n * 8, int(rng.integers(1, 65))):
            buf[int(pos) // 8] ^= 1 << (int(pos) % 8)
        return bytes(buf)
    if kind == "cut":
        return bytes(buf[: int(rng.integers(0, n))])
    start = int(rng.integers(0, n))
    stop = min(n, start + int(rng.integers(1, 4097)))
    if kind == "zero":
        buf[start:stop] = bytes(stop - start)
        return bytes(buf)
    if kind == "dup":
        return bytes(buf[:stop] + buf[start:stop] + buf[stop:])
    raise ValueError(f"unknown mutation {kind!r}")


@dataclass
class Result:
    command: str
    outcome: str
    detail: str


def classify_run(code: int | None, err: str) -> str:
    """The outcome of one run from its exit code (None: hung) and stderr."""
    if code is None:
        return "hang"
    if "Traceback (most recent call last)" in err:
        return "traceback"
    if code == 0:
        return "ok"
    lines = [line for line in err.splitlines() if line.strip()]
    if code in (1, 2) and lines and lines[-1].startswith("cvatool: error: "):
        return "clean error"
    return "traceback"


def run(args: Sequence[str], cwd: Path, timeout: float) -> tuple[int | None, str]:
    """Run ``cvatool ARGS``; (exit code or None if it hung, stderr)."""
    proc = subprocess.Popen(
        [*ENTRY, *args],
        cwd=cwd,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        env={**os.environ, "TTY_COMPATIBLE": "0"},
    )
    try:
        _, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        return None, ""
    return proc.returncode, err


def log_commands(name: str, model: Path) -> list[list[str]]:
    return [
        ["inspect", name],
        ["convert", name, "out.parquet"],
        ["convert", name, "out.mcap"],
        ["identify", name, "-o", "models"],
        ["predict", str(model), name],
    ]


def model_commands(name: str, log: Path) -> list[list[str]]:
    return [["predict", name, str(log)], ["classify", name]]


def reference_model(work: Path) -> Path:
    """A model identified from the sample log (the input of the model mutations)."""
    out = work / "reference"
    code, err = run(["identify", str(SAMPLES / "explore_random.mcap"), "-o", str(out)], work, 600.0)
    if code != 0:
        raise SystemExit(f"fuzz: cannot identify the reference model: {err.strip()}")
    return out / "ball.json"


def one(
    i: int,
    seed: int,
    inputs: list[Path],
    model: Path,
    work: Path,
    timeout: float,
    keep: Path | None,
) -> list[Result]:
    """Mutation ``i``: its input, kind and bytes are drawn from ``(seed, i)``."""
    rng = np.random.default_rng([seed, i])
    source = inputs[int(rng.integers(0, len(inputs)))]
    kind = KINDS[int(rng.integers(0, len(KINDS)))]
    case = work / f"case{i}"
    case.mkdir()
    name = f"fuzz{i}{source.suffix}"
    (case / name).write_bytes(mutate(source.read_bytes(), rng, kind))
    commands = (
        model_commands(name, SAMPLES / "explore_random.mcap")
        if source.suffix == ".json"
        else log_commands(name, model)
    )
    results = []
    for args in commands:
        code, err = run(args, case, timeout)
        outcome = classify_run(code, err)
        tag = f"{' '.join(args[:1])} {source.name} {kind} (seed {seed}, run {i})"
        results.append(Result(" ".join(args[:1]), outcome, f"{tag}: {err.strip()[-400:]}"))
        if outcome in ("traceback", "hang") and keep is not None:
            keep.mkdir(parents=True, exist_ok=True)
            shutil.copy(case / name, keep / name)
    shutil.rmtree(case, ignore_errors=True)
    return results


def fuzz(
    runs: int, seed: int, jobs: int = 2, timeout: float = 120.0, keep: Path | None = None
) -> list[Result]:
    """Run ``runs`` mutations; every command run's :class:`Result`."""
    with tempfile.TemporaryDirectory(prefix="cvatool-fuzz-") as tmp:
        work = Path(tmp)
        model = reference_model(work)
        inputs = [*sorted(SAMPLES.glob("*.mcap")), *sorted(SAMPLES.glob("*.parquet")), model]
        with ThreadPoolExecutor(max_workers=jobs) as pool:
            done = pool.map(lambda i: one(i, seed, inputs, model, work, timeout, keep), range(runs))
            return [r for batch in done for r in batch]


def report(results: list[Result]) -> str:
    counts = Counter(r.outcome for r in results)
    per = Counter((r.command, r.outcome) for r in results)
    lines = [f"{len(results)} runs: " + ", ".join(f"{o} {counts[o]}" for o in OUTCOMES)]
    for command in sorted({r.command for r in results}):
        lines.append(f"  {command:9s} " + ", ".join(f"{o} {per[command, o]}" for o in OUTCOMES))
    lines += [f"  {r.outcome}: {r.detail}" for r in results if r.outcome in ("traceback", "hang")]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=300, help="mutated files (default 300)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--jobs", type=int, default=2, help="commands at once (default 2)")
    parser.add_argument(
        "--timeout",
        type=float,
        default=120.0,
        help="seconds before a run counts as a hang (default 120)",
    )
    parser.add_argument(
        "--keep",
        type=Path,
        default=REPO / "out" / "fuzz",
        help="where the inputs of tracebacks and hangs are kept",
    )
    args = parser.parse_args(argv)
    results = fuzz(args.runs, args.seed, args.jobs, args.timeout, args.keep)
    print(report(results))
    bad = sum(r.outcome in ("traceback", "hang") for r in results)
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())

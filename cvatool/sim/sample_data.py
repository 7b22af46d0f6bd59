"""Regenerate ``sample_data/`` deterministically, and check the shoot task's pass mark.

Usage::

    python -m cvatool.sim.sample_data OUTDIR          # what `make sample-data` runs
    python -m cvatool.sim.sample_data --shoot-check   # random and scripted success rates

``OUTDIR`` receives one ``explore`` log per opponent strategy
(:data:`STRATEGIES`), :data:`EPISODES` episodes of :data:`STEPS` steps each
(10 000 steps in all) with the default settings and seed :data:`SEED`, as
``explore_<strategy>.mcap``, plus ``explore_random.parquet`` (the same log as
Parquet, with the ground-truth columns ``truth.*`` and ``truncated``, which the
MCAP samples leave out to stay small).  The program prints, per log, the
fraction of steps in which each object is in full view (every feature of it
observed).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..contract import Log
from .agents import random_policy, scripted_policy
from .run import run
from .vec import VecSoccerEnv

STRATEGIES = ("stationary", "random", "forward-left", "forward-right")
EPISODES = 5
STEPS = 2000
SEED = 0


def sample_log(strategy: str, truth: bool = False) -> Log:
    """The sample ``explore`` log of one opponent strategy.

    ``truth`` adds the ground-truth columns and ``truncated`` (the Parquet
    sample has them; the MCAP samples leave them out, which keeps them a
    third of the size).
    """
    return run("explore", strategy, episodes=EPISODES, steps=STEPS, seed=SEED, truth=truth)


def generate(outdir: str | Path) -> dict[str, Log]:
    """Write every sample log into ``outdir`` (created if needed); return them by file name."""
    from .. import io

    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    logs: dict[str, Log] = {}
    for strategy in STRATEGIES:
        log = sample_log(strategy)
        name = f"explore_{strategy}.mcap"
        io.write_log(log, out / name)
        logs[name] = log
        if strategy == "random":
            full = sample_log(strategy, truth=True)
            io.write_log(full, out / "explore_random.parquet")
            logs["explore_random.parquet"] = full
    return logs


def view_fractions(log: Log) -> dict[str, float]:
    """Fraction of the rows in which each agent is in full view (all its features finite)."""
    t = log.table
    return {
        a: float(np.isfinite(t[log.outputs(a)].to_numpy()).all(axis=1).mean()) for a in log.agents
    }


def shoot_success(policy: str, episodes: int = 600, seed: int = 0) -> float:
    """Fraction of ``shoot`` episodes that end in a goal, under ``random`` or ``scripted``.

    All episodes run side by side in one :class:`~cvatool.sim.VecSoccerEnv`; each
    environment's first episode counts.
    """
    env = VecSoccerEnv(episodes, task="shoot", seed=seed)
    obs, _ = env.reset()
    rng = np.random.default_rng([seed, 2])
    ended = np.zeros(episodes, dtype=bool)
    goal = np.zeros(episodes, dtype=bool)
    while not ended.all():
        a = random_policy(obs, rng) if policy == "random" else scripted_policy(obs)
        obs, _, terminated, truncated, _ = env.step(a)
        goal |= ~ended & terminated
        ended |= terminated | truncated
    return float(goal.mean())


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point (see the module's docstring)."""
    parser = argparse.ArgumentParser(
        prog="python -m cvatool.sim.sample_data", description=__doc__.splitlines()[0]
    )
    parser.add_argument("outdir", nargs="?", help="folder to write the sample logs into")
    parser.add_argument(
        "--shoot-check",
        action="store_true",
        help="print the random and scripted success rates on the shoot task",
    )
    parser.add_argument("--episodes", type=int, default=600, help="episodes per shoot check")
    parser.add_argument("--seed", type=int, default=0, help="seed of the shoot check")
    args = parser.parse_args(argv)
    if args.outdir is None and not args.shoot_check:
        parser.error("give OUTDIR and/or --shoot-check")
    if args.outdir is not None:
        for name, log in generate(args.outdir).items():
            fr = ", ".join(f"{a} {v:.1%}" for a, v in view_fractions(log).items())
            print(f"{Path(args.outdir) / name}: {len(log.table)} rows; in full view: {fr}")
    if args.shoot_check:
        for policy, lo, hi in (("random", 0.0, 0.10), ("scripted", 0.20, 0.70)):
            rate = shoot_success(policy, args.episodes, args.seed)
            ok = "ok" if lo <= rate < hi else "OUT OF RANGE"
            print(
                f"shoot, {policy} policy: {rate:.1%} of {args.episodes} episodes "
                f"(seed {args.seed}; pass mark {lo:.0%}-{hi:.0%}: {ok})"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Simulator speed: env-steps per second for one environment and for a batch of 1024.

Run: ``python bench/bench_sim.py`` (or ``python -m bench``).  Targets:
>= 20 000 steps/s for one :class:`~cvatool.sim.SoccerEnv` and >= 500 000
env-steps/s for a :class:`~cvatool.sim.VecSoccerEnv` of 1024, on one core.
Measured on the ``explore`` task with a ``random`` opponent (both robots move,
every camera frame has the occlusion test) and random learner actions; the
best of three repetitions is reported.
"""

from __future__ import annotations

import time

import numpy as np

from cvatool.sim import SoccerEnv, VecSoccerEnv


def bench_single(steps: int = 20_000, opponent: str = "random", repeats: int = 3) -> float:
    """Steps per second of one :class:`SoccerEnv` (best of ``repeats``)."""
    env = SoccerEnv(task="explore", opponent=opponent, max_steps=10**9)
    env.reset(seed=0)
    actions = np.random.default_rng(1).integers(0, 7, steps).tolist()
    best = 0.0
    for _ in range(repeats):
        t0 = time.perf_counter()
        for a in actions:
            env.step(a)
        best = max(best, steps / (time.perf_counter() - t0))
    return best


def bench_batch(
    num_envs: int = 1024, steps: int = 300, opponent: str = "random", repeats: int = 3
) -> float:
    """Env-steps per second of a :class:`VecSoccerEnv` of ``num_envs`` (best of ``repeats``)."""
    env = VecSoccerEnv(num_envs, task="explore", opponent=opponent, seed=0, max_steps=10**9)
    env.reset()
    actions = np.random.default_rng(1).integers(0, 7, (steps, num_envs))
    best = 0.0
    for _ in range(repeats):
        t0 = time.perf_counter()
        for a in actions:
            env.step(a)
        best = max(best, steps * num_envs / (time.perf_counter() - t0))
    return best


def main() -> None:
    """Print the single and batched figures and their ratio."""
    single = bench_single()
    batch = bench_batch()
    print(f"sim single env (explore, random opponent): {single:,.0f} steps/s (target 20,000)")
    print(
        f"sim batch of 1024 (explore, random opponent): {batch:,.0f} env-steps/s (target 500,000)"
    )
    print(f"sim batch / single: {batch / single:.1f}x")


if __name__ == "__main__":
    main()

"""Learner speed: online env-steps per second, and one offline sweep over 10^6 transitions.

Run: ``python bench/bench_rl.py`` (or ``python -m bench``).  Targets:
one offline sweep over 10^6 transitions <= 1 s (vectorised, no Python loop per
transition).  The online figure includes the simulator's own stepping.
"""

from __future__ import annotations

import time

import numpy as np

from cvatool.rl.macro import MacroTransitions
from cvatool.rl.offline import OfflineQ
from cvatool.rl.online import OnlineQLearning
from cvatool.rl.quantize import Standardizer
from cvatool.rl.states import CurrentEncoder


def bench_offline(n: int = 1_000_000, n_states: int = 20_000, seed: int = 0) -> dict[str, float]:
    """Time the preparation and the sweeps of :class:`OfflineQ` on ``n`` random transitions."""
    rng = np.random.default_rng(seed)
    s = rng.integers(0, n_states, n)
    tr = MacroTransitions(
        state=s,
        action=rng.integers(0, 7, n),
        reward=(rng.random(n) < 0.01).astype(float),
        discount=0.99 ** rng.integers(1, 10, n).astype(float),
        next_state=np.clip(s + rng.integers(-50, 50, n), 0, n_states - 1),
        terminated=rng.random(n) < 0.01,
        ticks=np.ones(n, dtype=np.int64),
    )
    t0 = time.perf_counter()
    one = OfflineQ(7, tol=0.0, max_sweeps=1).fit(tr, n_states)
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    ten = OfflineQ(7, tol=0.0, max_sweeps=11).fit(tr, n_states)
    total = time.perf_counter() - t0
    return {
        "transitions": n,
        "fit_with_one_sweep_s": first,
        "sweep_s": ten.sweep_seconds_,
        "prepare_s": total - 11 * ten.sweep_seconds_,
        "state_actions": one.coverage_.state_actions,
    }


def bench_online(num_envs: int = 256, episodes: int = 2000, seed: int = 0) -> dict[str, float]:
    """Env-steps per second of online learning in the simulator (shoot, current ball state)."""
    from cvatool.sim import VecSoccerEnv

    st = Standardizer()
    st.mean_, st.std_ = np.array([128.0, 120.0]), np.array([64.0, 60.0])
    enc = CurrentEncoder(["y.ball.xc", "y.ball.yc"], st)
    env = VecSoccerEnv(num_envs, task="shoot", seed=seed)
    learner = OnlineQLearning(enc, episodes=episodes, seed=seed).fit(env)
    env2 = VecSoccerEnv(num_envs, task="shoot", seed=seed)
    env2.reset()
    a = np.zeros(num_envs, dtype=np.int64)
    t0 = time.perf_counter()
    for _ in range(300):
        env2.step(a)
    sim_sps = 300 * num_envs / (time.perf_counter() - t0)
    return {
        "num_envs": num_envs,
        "learn_env_steps_per_s": learner.stats_.steps_per_second,
        "sim_only_env_steps_per_s": sim_sps,
    }


def main() -> None:
    """Print both figures."""
    off = bench_offline()
    print(
        f"rl offline: one sweep over {off['transitions']:,} transitions "
        f"{off['sweep_s'] * 1e3:.1f} ms (target <= 1000 ms); preparation "
        f"{off['prepare_s'] * 1e3:.0f} ms; {off['state_actions']:,} state-actions"
    )
    on = bench_online()
    print(
        f"rl online: {on['learn_env_steps_per_s']:,.0f} env-steps/s learning with "
        f"{on['num_envs']} envs (the simulator alone: {on['sim_only_env_steps_per_s']:,.0f}/s)"
    )


if __name__ == "__main__":
    main()

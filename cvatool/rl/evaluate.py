"""Evaluation of a policy in batched environments: success rate with a Wilson interval.

Success = an episode with a positive reward (the goal in ``shoot``, the hit
partner in ``pass``); the rate comes with a 95 % Wilson score interval.
Every environment of the batch runs a fixed quota of episodes so that short
(successful) episodes are not over-counted.  :func:`evaluate_named_policy`
is what ``cvatool evaluate`` runs: a Q-table file's greedy policy
(:mod:`cvatool.rl.policy`) or a baseline.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ModelError, OptionError
from .config import LearnConfig
from .online import VecEnv
from .policy import FunctionPolicy, GreedyQPolicy, Policy
from .qlearning import QTable
from .states import StateEncoder

__all__ = [
    "BASELINES",
    "Evaluation",
    "evaluate_named_policy",
    "evaluate_policy",
    "evaluate_table",
    "table_policy",
    "wilson_interval",
]


def wilson_interval(successes: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion (95 % by default).

    Examples
    --------
    >>> lo, hi = wilson_interval(50, 100)
    >>> round(lo, 4), round(hi, 4)
    (0.4038, 0.5962)
    """
    if n <= 0:
        return (float("nan"), float("nan"))
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    # the interval always holds p; clamp the rounding at p = 0 or 1
    return (min(max(0.0, centre - half), p), max(min(1.0, centre + half), p))


@dataclass(frozen=True)
class Evaluation:
    """Outcome of evaluating a policy.

    Attributes
    ----------
    episodes, successes : int
    success_rate : float
    ci_low, ci_high : float
        95 % Wilson interval of the success rate.
    mean_steps : float
        Mean episode length (ticks).
    mean_return : float
        Mean undiscounted return.
    decisions, fallback_decisions : int
        Decisions of a greedy Q policy and how many used the fallback (0 for baselines).
    """

    episodes: int
    successes: int
    success_rate: float
    ci_low: float
    ci_high: float
    mean_steps: float
    mean_return: float
    decisions: int = 0
    fallback_decisions: int = 0


def evaluate_policy(
    env: VecEnv, policy: Policy, episodes: int, progress: Callable[[int, int], None] | None = None
) -> Evaluation:
    """Run ``policy`` in ``env`` for exactly ``episodes`` episodes (a quota per environment).

    ``progress(done, episodes)`` is called as episodes end.
    """
    obs, _ = env.reset()
    b = obs.shape[0]
    quota = np.full(b, episodes // b) + (np.arange(b) < episodes % b)
    finished = np.zeros(b, dtype=np.int64)
    a = policy.reset(obs, list(env.feature_names))
    steps = np.zeros(b, dtype=np.int64)
    ret = np.zeros(b)
    success = np.zeros(b, dtype=bool)
    n_succ, total_steps, total_ret, n_ep = 0, 0, 0.0, 0
    while np.any(finished < quota):
        obs, reward, term, trunc, info = env.step(a)
        r = np.asarray(reward, dtype=float)
        steps += 1
        ret += r
        success |= r > 0
        ended = np.asarray(term, dtype=bool) | np.asarray(trunc, dtype=bool)
        count = ended & (finished < quota)
        if count.any():
            n_succ += int(success[count].sum())
            total_steps += int(steps[count].sum())
            total_ret += float(ret[count].sum())
            n_ep += int(count.sum())
            if progress is not None:
                progress(n_ep, episodes)
        finished += ended
        steps[ended] = 0
        ret[ended] = 0.0
        success[ended] = False
        a = policy.step(obs, ended, info.get("final_obs"))
    lo, hi = wilson_interval(n_succ, n_ep)
    return Evaluation(
        episodes=n_ep,
        successes=n_succ,
        success_rate=n_succ / max(n_ep, 1),
        ci_low=lo,
        ci_high=hi,
        mean_steps=total_steps / max(n_ep, 1),
        mean_return=total_ret / max(n_ep, 1),
        decisions=int(getattr(policy, "decisions_", 0)),
        fallback_decisions=int(getattr(policy, "fallbacks_", 0)),
    )


def table_policy(
    table: QTable,
    encoder: StateEncoder,
    task: str,
    *,
    config: LearnConfig | None = None,
    seed: int | None = 0,
) -> GreedyQPolicy:
    """The greedy policy of an in-memory table, as ``cvatool evaluate`` runs a file.

    The holds and the fallback are ``config``'s for ``task`` (default
    ``LearnConfig()``), the scripted fallback the simulator's script, ``seed``
    the random fallback's.
    """
    from .. import sim

    cfg = config or LearnConfig()
    return GreedyQPolicy(
        table,
        encoder,
        max_hold=cfg.max_hold,
        min_hold=cfg.min_hold_for(task),
        fallback=cfg.fallback,
        seed=seed,
        scripted=sim.scripted_policy,
    )


def evaluate_table(
    table: QTable,
    encoder: StateEncoder,
    task: str,
    *,
    config: LearnConfig | None = None,
    episodes: int = 1000,
    seed: int | None = 0,
    num_envs: int = 100,
    settings: Any = None,
) -> Evaluation:
    """An in-memory table's greedy policy (:func:`table_policy`) in the simulator.

    The same seed, environments and settings give what
    :func:`evaluate_named_policy` gives for the table written with that
    configuration.
    """
    from .. import sim

    policy = table_policy(table, encoder, task, config=config, seed=seed)
    env = sim.VecSoccerEnv(min(num_envs, episodes), task=task, seed=seed, settings=settings)
    return evaluate_policy(env, policy, episodes)


BASELINES = ("scripted", "random", "oracle")
"""The simulator's own policies ``cvatool evaluate --policy`` accepts beside a Q-table."""


def _baseline(name: str, seed: int | None, env: object) -> Policy:
    from .. import sim

    if name == "oracle":
        from ..sim.oracle import OraclePolicy

        return OraclePolicy(env)
    if name == "scripted":
        return FunctionPolicy(sim.scripted_policy)
    rng = np.random.default_rng(seed)
    return FunctionPolicy(lambda obs: sim.random_policy(obs, rng))


def evaluate_named_policy(
    policy: str,
    *,
    task: str | None = None,
    episodes: int = 1000,
    seed: int | None = 0,
    num_envs: int = 100,
    fallback: str | None = None,
    max_hold: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    settings: Any = None,
) -> tuple[Evaluation, str]:
    """Evaluate a Q-table file, or a baseline (``scripted``, ``random``, ``oracle``), in the sim.

    ``settings`` (a :class:`cvatool.sim.Settings`) default to the simulator's.
    Returns the evaluation and the task used (default: the table's own task);
    ``progress(done, episodes)`` is called as episodes end.
    The ``oracle`` is the planner on the true world state
    (:mod:`cvatool.sim.oracle`): the task's ceiling, not a learner.
    """
    from .. import sim

    if policy in BASELINES:
        if task is None:
            raise OptionError(
                "task", None, ("shoot", "pass"), f"the {policy} baseline needs a task"
            )
        env = sim.VecSoccerEnv(min(num_envs, episodes), task=task, seed=seed, settings=settings)
        return evaluate_policy(env, _baseline(policy, seed, env), episodes, progress), task
    else:
        from .qtable import read_qtable

        qf = read_qtable(policy)
        table_task = qf.metadata.get("task")
        task = task or table_task
        if task is None:
            raise OptionError(
                "task", None, ("shoot", "pass"), f"{policy}: the Q-table records no task"
            )
        names = sim.feature_names(task == "pass")
        missing = [c for c in qf.encoder.obs_columns if c not in names]
        if missing:
            raise ModelError(policy, f"the {task!r} task does not observe {missing}")
        pol: Policy = GreedyQPolicy.from_file(
            qf, seed=seed, scripted=sim.scripted_policy, max_hold=max_hold, fallback=fallback
        )
    env = sim.VecSoccerEnv(min(num_envs, episodes), task=task, seed=seed, settings=settings)
    return evaluate_policy(env, pol, episodes, progress), task

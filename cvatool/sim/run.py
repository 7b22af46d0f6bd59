"""Generate logs in the contract (what ``cvatool sim`` writes).

Each row ``t`` of an episode holds the observation ``y(t)`` seen before the
command, the command ``u(t)`` chosen on it, the reward received after it and
``done`` (the episode ended after it): so ``y(t)`` depends on ``u(t-1)`` and
earlier, as the CVA past/future split expects.  Episodes are simulated side
by side in batches of :data:`BATCH` environments; the content depends only on
the arguments, never on the machine.  A batch of one episode (``episodes=1``,
or the last of 257) runs on the scalar world of :class:`~cvatool.sim.SoccerEnv`,
which follows the batched code to the last bits of ``math`` versus numpy, about
ten times faster, its rows filled into preallocated blocks.
"""

from __future__ import annotations

import json
from collections.abc import Callable

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from ..contract import CONTRACT_KEY, CONTRACT_VERSION, Log
from ..errors import OptionError
from ._rows import TRUTH_NAMES as TRUTH_NAMES
from ._rows import batch_frame, truth_now
from ._single_episode import BLOCK as BLOCK
from ._single_episode import one_episode
from .agents import PolicyFactory
from .final_obs import final_observations_json
from .learners import Policy, _make_policy
from .log_keys import (
    FINAL_OBS_KEY,
    OPPONENT_KEY,
    POLICY_KEY,
    SEED_KEY,
    SETTINGS_KEY,
    TASK_KEY,
    UNITS_KEY,
)
from .settings import UNITS, Settings
from .tasks import DEFAULT_OPPONENT, check_task
from .vec import VecSoccerEnv

BATCH = 256
"""Episodes simulated together (fixed, so that the content never depends on it)."""

SCALAR_SINGLE = True
"""A batch of one episode runs on the scalar world (the batched code when False: tests)."""

ProgressFn = Callable[[int, int], None]
"""Called with (steps simulated so far, total steps), for a progress bar."""


def policy_name(policy: Policy, task: str) -> str:
    """The policy's name as recorded in the log's metadata."""
    if policy is None:
        return "explore" if task == "explore" else "random"
    if hasattr(policy, "make"):
        return str(policy)
    if callable(policy):
        return getattr(policy, "__name__", "callable")
    return str(policy)


def run(
    task: str = "explore",
    opponent: str | None = None,
    episodes: int = 1,
    steps: int | None = None,
    seed: int | None = 0,
    settings: Settings | None = None,
    policy: Policy = None,
    progress: ProgressFn | None = None,
    truth: bool = True,
    *,
    opponent_policy: PolicyFactory | None = None,
) -> Log:
    """Simulate ``episodes`` episodes and return them as one log.

    Parameters
    ----------
    task : {"explore", "shoot", "pass"}
    opponent : str, optional
        The opponent's strategy (default by task: explore random, shoot none,
        pass chaser); ``none`` leaves out the ``agent`` columns.
    episodes : int
        Number of episodes (>= 1).
    steps : int, optional
        Maximum steps per episode (truncation); default the task's
        (``explore.max_steps`` 2000, ``shoot.max_steps`` and
        ``passing.max_steps`` 150).  ``explore`` episodes always run this long.
    seed : int, optional
        Seed of all randomness; the same seed and arguments give the same log.
    settings : Settings, optional
    policy : str, path, callable or BatchPolicy, optional
        The learner: ``"explore"`` (random actions held ``explore.hold_min``..
        ``hold_max`` steps; default for explore), ``"random"`` (a random action
        each step; default otherwise), ``"scripted"`` (drive at the ball's
        image position), ``"mixed"`` (segments of the script and of random
        held actions, :class:`~cvatool.sim.agents.MixedPolicy`: logs for offline
        learning), ``"oracle"`` (shoot and pass: the planner on the true
        world state of :mod:`cvatool.sim.oracle`, a ceiling), a Q-table path
        (read in the minimal form of
        :func:`~cvatool.sim.load_policy`), a :class:`~cvatool.sim.agents.PolicyFactory`
        (a fresh policy per batch; ``cvatool.rl.greedy_policy_factory(path)``
        for a ``cvatool learn`` table of any state kind), a function
        ``obs (B, F) -> action ids (B,)``, or an object with
        ``reset(obs, feature_names)`` and ``step(obs, ended, final_obs)``.
    progress : callable, optional
        ``progress(done, total)`` after each batch step.
    truth : bool
        Add the ground-truth columns and ``truncated`` (docs/contract.md, section 1); False
        leaves them out.
    opponent_policy : PolicyFactory, optional
        What makes the policy of a ``policy:PATH`` opponent.

    Returns
    -------
    Log
        Columns ``timestamp`` (ns, one dt per row, increasing over the whole
        log), ``episode``, ``u.v``, ``u.phi``, the ``y.*`` features, ``reward``,
        ``done`` and (with ``truth``) ``truncated`` (the episode hit its step
        limit) and the ground truth of the instant each row's ``y`` was seen,
        in world units: ``truth.learner.{x,y,theta}``,
        ``truth.agent.{x,y,theta}`` (with an opponent) and
        ``truth.ball.{x,y,vx,vy}``; metadata ``cvatool.contract``, ``cvatool.units`` (JSON),
        ``cvatool.sim.settings`` (the full settings, JSON), ``cvatool.sim.task``,
        ``cvatool.sim.opponent``, ``cvatool.sim.policy``, ``cvatool.sim.seed``.

    Raises
    ------
    SettingsError
        Bad task or opponent.
    OptionError
        Bad policy, episode or step counts.

    Examples
    --------
    >>> log = run("explore", "stationary", episodes=2, steps=50, seed=0)
    >>> len(log.table), log.agents
    (100, ['ball', 'goal', 'line', 'agent'])
    """
    s = settings if settings is not None else Settings()
    check_task(task)
    if episodes < 1:
        raise OptionError("episodes", episodes, "an integer >= 1")
    if steps is not None and steps < 1:
        raise OptionError("steps", steps, "an integer >= 1")
    opp = opponent if opponent is not None else DEFAULT_OPPONENT[task]
    root = np.random.default_rng(seed)
    batch_seeds = root.integers(0, 2**63 - 1, size=(episodes + BATCH - 1) // BATCH)
    frames: list[pd.DataFrame] = []
    total = episodes * (steps if steps is not None else _default_steps(task, s))
    done_steps = 0
    finals: list[NDArray[np.float64]] = []  # each episode's observation after its last step
    for b, bseed in enumerate(batch_seeds.tolist()):
        n = min(BATCH, episodes - b * BATCH)
        if n == 1 and SCALAR_SINGLE and not opp.startswith("policy:"):
            # one environment: the scalar world, rows built in blocks
            frame, final = one_episode(
                task,
                opp,
                s,
                int(bseed),
                steps,
                policy,
                b * BATCH,
                truth,
                progress,
                done_steps,
                total,
            )
            done_steps += len(frame)
            frames.append(frame)
            finals.append(final[None])
            continue
        env = VecSoccerEnv(
            n,
            task=task,
            opponent=opp,
            settings=s,
            seed=int(bseed),
            max_steps=steps,
            opponent_policy=opponent_policy,
        )
        pol_rng = np.random.default_rng([int(bseed), 1])
        pol = _make_policy(policy, task, n, s, pol_rng, int(bseed) % 2**32, env)
        obs, _ = env.reset()
        a = np.asarray(pol.reset(obs, env.feature_names), dtype=np.int64)
        live = np.ones(n, dtype=bool)
        final_obs = np.full_like(obs, np.nan)
        ys, acts, rews, dones, truncs, alive, truths = [], [], [], [], [], [], []
        while True:
            ys.append(obs)
            if truth:
                truths.append(truth_now(env))
            acts.append(a)
            alive.append(live.copy())
            obs, r, te, tr, info = env.step(a)
            ended = te | tr
            rews.append(r)
            dones.append(ended)
            truncs.append(tr)
            first_end = ended & live  # the end of an environment's first (logged) episode
            final_obs[first_end] = info["final_obs"][first_end]
            live &= ~ended
            if not live.any():
                break
            a = np.asarray(pol.step(obs, ended, info["final_obs"]), dtype=np.int64)
            if progress is not None:
                done_steps += n
                progress(min(done_steps, total), total)
        frames.append(
            batch_frame(
                env.feature_names,
                ys,
                acts,
                rews,
                dones,
                alive,
                b * BATCH,
                truncs if truth else None,
                truths if truth else None,
            )
        )
        finals.append(final_obs)
    table = (
        pd.concat(frames, ignore_index=True)
        .sort_values(["episode", "_t"], kind="stable")
        .drop(columns="_t")
        .reset_index(drop=True)
    )
    table.insert(0, "timestamp", (np.arange(len(table), dtype=np.int64) * int(round(s.dt * 1e9))))
    metadata = {
        CONTRACT_KEY: CONTRACT_VERSION,
        UNITS_KEY: json.dumps(UNITS, sort_keys=True),
        SETTINGS_KEY: s.to_json(),
        TASK_KEY: task,
        OPPONENT_KEY: opp,
        POLICY_KEY: policy_name(policy, task),
        SEED_KEY: "" if seed is None else str(seed),
        FINAL_OBS_KEY: final_observations_json(
            [c for c in table.columns if c.startswith("y.")], np.concatenate(finals)
        ),
    }
    return Log(table=table, metadata=metadata, source="<sim>")


def _default_steps(task: str, s: Settings) -> int:
    from .tasks import max_steps

    return max_steps(task, s)

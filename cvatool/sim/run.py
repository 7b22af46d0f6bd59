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

from ..contract import CONTRACT_VERSION, Log
from ..errors import OptionError
from .agents import BatchPolicy, PolicyFactory
from .final_obs import FINAL_OBS_KEY, final_observations_json
from .learners import Policy, _make_policy
from .settings import UNITS, Settings
from .tasks import DEFAULT_OPPONENT, check_task
from .vec import VecSoccerEnv
from .world import ACTIONS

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
            frame, final = _one_episode(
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
                truths.append(_truth(env))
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
            _frame(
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
        "cvatool.contract": CONTRACT_VERSION,
        "cvatool.units": json.dumps(UNITS, sort_keys=True),
        "cvatool.sim.settings": s.to_json(),
        "cvatool.sim.task": task,
        "cvatool.sim.opponent": opp,
        "cvatool.sim.policy": policy_name(policy, task),
        "cvatool.sim.seed": "" if seed is None else str(seed),
        FINAL_OBS_KEY: final_observations_json(
            [c for c in table.columns if c.startswith("y.")], np.concatenate(finals)
        ),
    }
    return Log(table=table, metadata=metadata, source="<sim>")


def _default_steps(task: str, s: Settings) -> int:
    from .tasks import max_steps

    return max_steps(task, s)


TRUTH_NAMES = (
    "learner.x",
    "learner.y",
    "learner.theta",
    "agent.x",
    "agent.y",
    "agent.theta",
    "ball.x",
    "ball.y",
    "ball.vx",
    "ball.vy",
)
"""The ground-truth columns (``truth.`` + these), the ``agent.*`` ones only with an opponent."""


def _truth(env: VecSoccerEnv) -> NDArray[np.float64]:
    """The world state now, one row per environment, in :data:`TRUTH_NAMES` order."""
    w = env.world
    cols = [w.rx[:, 0], w.ry[:, 0], w.th[:, 0]]
    if w.n_robots == 2:
        cols += [w.rx[:, 1], w.ry[:, 1], w.th[:, 1]]
    cols += [w.bx, w.by, w.bvx, w.bvy]
    return np.stack(cols, axis=1)


def _frame(
    names: list[str],
    ys: list[NDArray[np.float64]],
    acts: list[NDArray[np.int64]],
    rews: list[NDArray[np.float64]],
    dones: list[NDArray[np.bool_]],
    alive: list[NDArray[np.bool_]],
    first_episode: int,
    truncs: list[NDArray[np.bool_]] | None = None,
    truths: list[NDArray[np.float64]] | None = None,
) -> pd.DataFrame:
    """Rows of the first episode of each environment of one batch, time-major."""
    keep = np.stack(alive)  # (T, n)
    t_idx, e_idx = np.nonzero(keep)
    return _columns(
        names,
        (e_idx + first_episode).astype(np.int64),
        t_idx.astype(np.int64),
        np.stack(ys)[t_idx, e_idx],
        np.stack(acts)[t_idx, e_idx],
        np.stack(rews)[t_idx, e_idx],
        np.stack(dones)[t_idx, e_idx],
        None if truncs is None else np.stack(truncs)[t_idx, e_idx],
        None if truths is None else np.stack(truths)[t_idx, e_idx],
    )


def _columns(
    names: list[str],
    episode: NDArray[np.int64],
    t: NDArray[np.int64],
    y: NDArray[np.float64],
    a: NDArray[np.int64],
    reward: NDArray[np.float64],
    done: NDArray[np.bool_],
    truncated: NDArray[np.bool_] | None,
    truth: NDArray[np.float64] | None,
) -> pd.DataFrame:
    """The log's columns from flat per-row arrays (``_t``: the step within the episode)."""
    cols: dict[str, object] = {
        "episode": episode,
        "_t": t,
        "u.v": ACTIONS[a, 0].astype(np.float64),
        "u.phi": ACTIONS[a, 1].astype(np.float64),
    }
    for j, name in enumerate(names):
        cols[name] = y[:, j]
    cols["reward"] = reward.astype(np.float64)
    cols["done"] = done.astype(bool)
    if truncated is not None:
        cols["truncated"] = truncated.astype(bool)
    if truth is not None:
        names_kept = [
            k
            for k in TRUTH_NAMES
            if truth.shape[1] == len(TRUTH_NAMES) or not k.startswith("agent.")
        ]
        for j, k in enumerate(names_kept):
            cols[f"truth.{k}"] = truth[:, j]
    return pd.DataFrame(cols)


BLOCK = 8192
"""Rows of a single-environment episode filled in place before the next block is allocated."""


def _one_episode(
    task: str,
    opp: str,
    s: Settings,
    seed: int,
    steps: int | None,
    policy: Policy,
    episode: int,
    truth: bool,
    progress: ProgressFn | None,
    done_before: int,
    total: int,
) -> tuple[pd.DataFrame, NDArray[np.float64]]:
    """One episode of a batch of one, on :class:`SoccerEnv`'s scalar world.

    A ``VecSoccerEnv(1)`` pays numpy's per-call cost for every operation of a
    step; the scalar twin (``SoccerEnv``) draws the same random numbers in
    the same order (it equals the batched code to the last bits of ``math``
    versus numpy), so the log is the one the batched path gives, built about
    ten times faster.  Rows go into preallocated blocks of :data:`BLOCK`.
    Returns the rows and the observation after the last step.
    """
    from .env import SoccerEnv

    env = SoccerEnv(task=task, opponent=opp, settings=s, max_steps=steps)
    obs, _ = env.reset(seed=seed)
    names = env.feature_names
    f = env._fast  # the scalar world's state: the ground truth of each row
    two = f.nr == 2
    pol_rng = np.random.default_rng([seed, 1])
    name = policy if isinstance(policy, str) else None
    held = name == "explore" or (policy is None and task == "explore")
    hold_min, hold_max = s.explore.hold_min, s.explore.hold_max
    act, left = 0, 0
    pol: BatchPolicy | None = None
    if held:
        # HeldRandomPolicy's draws for one environment, on Python ints (a scalar
        # draw takes the same bits as a draw of size 1)
        act = int(pol_rng.integers(0, len(ACTIONS)))
        left = int(pol_rng.integers(hold_min, hold_max + 1)) - 1
        a = act
    else:
        pol = _make_policy(policy, task, 1, s, pol_rng, seed % 2**32)
        a = int(np.asarray(pol.reset(obs[None], names), dtype=np.int64)[0])
    width = len(TRUTH_NAMES) if two else len(TRUTH_NAMES) - 3
    blocks: list[
        tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]
    ] = []
    ys, acts = np.empty((BLOCK, len(names))), np.empty(BLOCK, dtype=np.int64)
    rews, truths = np.empty(BLOCK), np.empty((BLOCK, width))
    i, rows, ended, cut = 0, 0, False, False
    no_end = np.zeros(1, dtype=bool)
    while True:
        ys[i] = obs
        if truth:
            if two:
                truths[i] = (
                    f.rx[0],
                    f.ry[0],
                    f.th[0],
                    f.rx[1],
                    f.ry[1],
                    f.th[1],
                    f.bx,
                    f.by,
                    f.bvx,
                    f.bvy,
                )
            else:
                truths[i] = (f.rx[0], f.ry[0], f.th[0], f.bx, f.by, f.bvx, f.bvy)
        acts[i] = a
        # the held draws are valid ids: skip step()'s checks; a given policy's are checked
        obs, r, te, tr, _ = env._step(a) if held else env.step(a)
        rews[i] = r
        i += 1
        if te or tr:
            ended, cut = True, tr
        if ended or i == BLOCK:
            blocks.append((ys[:i].copy(), acts[:i].copy(), rews[:i].copy(), truths[:i].copy()))
            rows += i
            i = 0
            if progress is not None:
                progress(min(done_before + rows, total), total)
        if ended:
            break
        if held:
            if left <= 0:
                act = int(pol_rng.integers(0, len(ACTIONS)))
                left = int(pol_rng.integers(hold_min, hold_max + 1))
            left -= 1
            a = act
        else:
            assert pol is not None
            a = int(np.asarray(pol.step(obs[None], no_end, obs[None]), dtype=np.int64)[0])
    y = np.concatenate([b[0] for b in blocks])
    done = np.zeros(rows, dtype=bool)
    done[-1] = True
    trunc = np.zeros(rows, dtype=bool)
    trunc[-1] = cut
    return _columns(
        names,
        np.full(rows, episode, dtype=np.int64),
        np.arange(rows),
        y,
        np.concatenate([b[1] for b in blocks]),
        np.concatenate([b[2] for b in blocks]),
        done,
        trunc if truth else None,
        np.concatenate([b[3] for b in blocks]) if truth else None,
    ), obs

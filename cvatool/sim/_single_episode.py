"""One episode of a batch of one, on the scalar world of :class:`~cvatool.sim.SoccerEnv`.

Used by :func:`cvatool.sim.run.run`, which re-exports :data:`BLOCK`.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from ._rows import TRUTH_NAMES, log_columns
from .agents import BatchPolicy
from .learners import Policy, _make_policy
from .settings import Settings
from .world import ACTIONS

BLOCK = 8192
"""Rows of a single-environment episode filled in place before the next block is allocated."""


def one_episode(
    task: str,
    opp: str,
    s: Settings,
    seed: int,
    steps: int | None,
    policy: Policy,
    episode: int,
    truth: bool,
    progress: Callable[[int, int], None] | None,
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
    return log_columns(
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

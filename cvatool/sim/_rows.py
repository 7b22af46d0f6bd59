"""The log's rows: the columns of ``cvatool sim``'s table from per-step arrays.

Used by :func:`cvatool.sim.run.run`, which re-exports :data:`TRUTH_NAMES`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from .world import ACTIONS

if TYPE_CHECKING:
    from .vec import VecSoccerEnv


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


def truth_now(env: VecSoccerEnv) -> NDArray[np.float64]:
    """The world state now, one row per environment, in :data:`TRUTH_NAMES` order."""
    w = env.world
    cols = [w.rx[:, 0], w.ry[:, 0], w.th[:, 0]]
    if w.n_robots == 2:
        cols += [w.rx[:, 1], w.ry[:, 1], w.th[:, 1]]
    cols += [w.bx, w.by, w.bvx, w.bvy]
    return np.stack(cols, axis=1)


def batch_frame(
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
    return log_columns(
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


def log_columns(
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

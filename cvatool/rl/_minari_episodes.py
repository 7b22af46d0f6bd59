"""A log's episodes as Minari episode buffers (what :func:`cvatool.rl.minari.export_logs` writes).

The row conventions are :mod:`cvatool.rl.minari`'s: an episode of N rows and
its final observation give N transitions; without a final observation the
last row becomes it and the episode ends truncated there.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from ..contract import Log


def action_ids(u: NDArray[np.float64]) -> NDArray[np.int64] | None:
    """The simulator's action ids of (v, phi) rows, or None if a row is not on its grid."""
    from ..sim.world import ACTIONS

    if not np.isfinite(u).all():
        return None
    match = (u[:, None, :] == ACTIONS[None, :, :].astype(np.float64)).all(axis=2)
    if not match.any(axis=1).all():
        return None
    return np.asarray(match.argmax(axis=1), dtype=np.int64)


def episode_rows(log: Log) -> list[NDArray[np.int64]]:
    """Row indices of each episode, in the order the episodes start."""
    episode = log.table["episode"].to_numpy(np.int64)
    _, first = np.unique(episode, return_index=True)
    return [np.flatnonzero(episode == episode[i]) for i in sorted(first)]


def episode_finals(log: Log, names: list[str]) -> NDArray[np.float64] | None:
    """The final observation of each episode (columns ``names``) that a simulated log kept."""
    from ..sim.final_obs import final_observations

    got = final_observations(log.metadata)
    if got is None:
        return None
    columns, values = got
    where = {c: i for i, c in enumerate(columns)}
    if any(n not in where for n in names):
        return None
    return values[:, [where[n] for n in names]]


def episode_buffer(
    cls: Any,
    log: Log,
    rows: NDArray[np.int64],
    names: list[str],
    inputs: list[str],
    truth: list[str],
    discrete: bool,
    final: NDArray[np.float64] | None,
    index: int,
) -> tuple[Any, bool]:
    """One episode as a Minari EpisodeBuffer, and whether it had to be cut (no final obs)."""
    t = log.table.iloc[rows]
    y = t[names].to_numpy(np.float64)
    u = t[inputs].to_numpy(np.float64)
    reward = t["reward"].to_numpy(np.float64) if "reward" in t else np.zeros(len(t))
    reward = np.where(np.isnan(reward), 0.0, reward)
    done = t["done"].to_numpy(bool) if "done" in t else np.zeros(len(t), dtype=bool)
    trunc = t["truncated"].to_numpy(bool) if "truncated" in t else np.zeros(len(t), dtype=bool)
    stamps = (
        t["timestamp"].to_numpy(np.int64) if "timestamp" in t else np.arange(len(t), dtype=np.int64)
    )
    extra = {c: t[c].to_numpy(np.float64) for c in truth}
    cut = final is None
    if cut:  # the last row is the final observation; its command is not a transition
        if len(t) < 2:
            return None, True
        obs, final, n = y[:-1], y[-1], len(t) - 1
        term, tr = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
        tr[-1] = True
        last_stamp = int(stamps[-1])
        stamps = stamps[:-1]
        extra_last = {c: float(v[-1]) for c, v in extra.items()}
        extra = {c: v[:-1] for c, v in extra.items()}
    else:
        obs, n = y, len(t)
        tr = trunc.copy()
        term = done & ~trunc
        if not done[-1]:  # the log stops inside this episode
            tr[-1] = True
        step = int(np.median(np.diff(stamps))) if len(stamps) > 1 else 0
        last_stamp = int(stamps[-1]) + step
        extra_last = {c: float("nan") for c in truth}
    ids = action_ids(u[:n]) if discrete else None
    actions = ids if ids is not None else u[:n]
    # lists, not 1-D arrays: Minari 0.5's arrow storage cannot read back a 1-D array info
    infos: dict[str, Any] = {"timestamp": np.r_[stamps, last_stamp].astype(np.int64).tolist()}
    for c in truth:
        infos[c] = np.r_[extra[c], extra_last[c]].tolist()
    buf = cls(
        id=index,
        observations=np.vstack([obs, np.asarray(final)[None]]),
        actions=actions,
        rewards=reward[:n].tolist(),
        terminations=term.tolist(),
        truncations=tr.tolist(),
        infos=infos,
    )
    return buf, cut

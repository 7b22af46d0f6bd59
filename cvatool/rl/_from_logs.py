"""Logs as the offline learner's input: rewarded logs, action ids, macro transitions.

The steps of :func:`cvatool.rl.offline_logs.learn_offline` that read the logs'
columns: :func:`read_rewarded_logs` (every row has a reward),
:func:`log_actions` (the inputs as action ids) and :func:`log_transitions`
(the held actions of every log as one set of semi-MDP transitions).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ..errors import LogError
from .config import LearnConfig
from .macro import MacroTransitions, macro_transitions
from .online import SIM_ACTIONS
from .quantize import StateIndex
from .states import StateEncoder

if TYPE_CHECKING:
    from ..contract import Log
    from ..io.mapping import Mapping


def read_rewarded_logs(
    logs: Sequence[str | Path], mapping: Mapping | None = None
) -> list[tuple[str, Log]]:
    """``(source, log)`` of each of ``logs``; a log without a reward in every row is a LogError."""
    from .. import io as cio

    tables: list[tuple[str, Log]] = []
    for path in logs:
        log = cio.read_log(path, mapping=mapping)
        if "reward" not in log.table.columns:
            raise LogError(path, "no 'reward' column: offline learning needs rewards")
        if log.table["reward"].isna().any():
            row = int(np.flatnonzero(log.table["reward"].isna().to_numpy())[0])
            raise LogError(
                path, f"'reward' has missing values (row {row}): offline learning needs rewards"
            )
        tables.append((str(path), log))
    return tables


def log_actions(u: NDArray[np.float64], names: Sequence[str], source: str) -> NDArray[np.int64]:
    """Action ids of logged inputs: rows of the sim's (v, phi) table, or one integer column."""
    if list(names) == ["u.v", "u.phi"]:
        match = (u[:, None, :] == SIM_ACTIONS[None]).all(axis=2)
        ok = match.any(axis=1)
        if not ok.all():
            row = int(np.flatnonzero(~ok)[0])
            bad = u[row].tolist()
            lost = [n for n, v in zip(names, bad, strict=True) if not np.isfinite(v)]
            if lost:
                raise LogError(
                    source,
                    f"input {', '.join(lost)} is not finite at row {row}: "
                    "learning from a log needs every command",
                )
            raise LogError(source, f"input {bad} at row {row} is not one of the 7 actions (v, phi)")
        ids: NDArray[np.int64] = np.argmax(match, axis=1).astype(np.int64)
        return ids
    if len(names) == 1:
        col = u[:, 0]
        with np.errstate(invalid="ignore"):
            wrong = ~np.isfinite(col) | (col != np.round(col)) | (col < 0)
        if np.any(wrong):
            row = int(np.flatnonzero(wrong)[0])
            raise LogError(
                source,
                f"column {names[0]} must hold action ids 0, 1, ... (row {row} holds {col[row]!r})",
            )
        return col.astype(np.int64)
    raise LogError(source, f"cannot map inputs {list(names)} to actions (need u.v, u.phi)")


def log_transitions(
    tables: Sequence[tuple[str, Log]],
    encoder: StateEncoder,
    index: StateIndex,
    cfg: LearnConfig,
    min_hold: int = 1,
) -> MacroTransitions:
    """The macro transitions of every log, their states numbered by ``index``.

    The holds are cut at the decision points of a policy with ``min_hold``,
    interrupted ones kept or dropped by ``cfg.interrupted``
    (:func:`~cvatool.rl.macro.macro_transitions`).

    Raises
    ------
    LogError
        A log lacks a column the state needs, holds inputs that are not
        actions, or a window the encoder refuses.
    """
    parts: list[MacroTransitions] = []
    for src, log in tables:
        t = log.table
        y = log_columns(log, list(encoder.obs_columns), src)
        in_cols = list(encoder.input_columns) or log.inputs
        u_state = log_columns(log, list(encoder.input_columns), src)
        actions = log_actions(log_columns(log, in_cols, src), in_cols, src)
        if np.any(actions >= cfg.n_actions):
            raise LogError(src, f"action ids must be below {cfg.n_actions}")
        episode = t["episode"].to_numpy(np.int64)
        done = t["done"].to_numpy(bool) if "done" in t.columns else np.zeros(len(t), dtype=bool)
        trunc = t["truncated"].to_numpy(bool) if "truncated" in t.columns else None
        try:
            codes = encoder.encode_log(u_state, y, episode)
        except ValueError as err:
            raise LogError(src, str(err)) from err
        ids = index.lookup(codes)
        parts.append(
            macro_transitions(
                ids,
                actions,
                t["reward"].to_numpy(float),
                episode,
                done,
                gamma=cfg.gamma,
                max_hold=cfg.max_hold,
                truncated=trunc,
                min_hold=min(min_hold, cfg.max_hold),
                interrupted=cfg.interrupted,
            )
        )
    return _concat(parts)


def log_columns(log: Log, cols: Sequence[str], source: str) -> NDArray[np.float64]:
    """The ``cols`` of ``log`` as a float matrix; a missing one is a LogError naming ``source``."""
    missing = [c for c in cols if c not in log.table.columns]
    if missing:
        names = ", ".join(repr(c) for c in missing)
        raise LogError(source, f"no column {names} (the state needs it)")
    return np.asarray(log.table[list(cols)].to_numpy(dtype=float)).reshape(len(log.table), -1)


def _concat(parts: Sequence[MacroTransitions]) -> MacroTransitions:
    def cat(name: str) -> Any:
        return np.concatenate([getattr(p, name) for p in parts])

    offsets = np.cumsum([0] + [len(p) for p in parts[:-1]])
    following = np.concatenate(
        [
            np.where(p.following >= 0, p.following + off, -1)
            if p.following is not None
            else np.full(len(p), -1)
            for p, off in zip(parts, offsets, strict=True)
        ]
    )
    return MacroTransitions(
        cat("state"),
        cat("action"),
        cat("reward"),
        cat("discount"),
        cat("next_state"),
        cat("terminated"),
        cat("ticks"),
        sum(p.dropped_tails for p in parts),
        following.astype(np.int64),
    )

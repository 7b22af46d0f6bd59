"""High-level learning entry points (what ``cvatool learn`` calls).

- :func:`make_encoder`: the state of a task from a models folder (``cva``,
  ``current``) or from log columns (``discrete``).
- :func:`learn_online`: Q-learning in the simulator's batched environments.
- :func:`learn_offline`: the offline sweeps on macro transitions built from logs.

Both return a :class:`LearnResult` that :func:`cvatool.rl.qtable.write_qtable` stores.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import __version__
from ..errors import LogError, ModelError, OptionError
from ..ident.model import Model
from .estimators import load_task_models, task_agents
from .macro import DEFAULT_MAX_HOLD, MacroTransitions, macro_transitions
from .offline import OfflineQ
from .online import SIM_ACTIONS, OnlineQLearning
from .qlearning import QTable
from .quantize import PAPER_BINS, Standardizer, StateIndex
from .states import CurrentEncoder, CVAEncoder, DiscreteEncoder, StateEncoder

STATE_KINDS = ("cva", "current", "discrete")


@dataclass
class LearnResult:
    """A learned table, its state encoder and the facts for the file's metadata."""

    table: QTable
    encoder: StateEncoder
    info: dict[str, Any] = field(default_factory=dict)


def make_encoder(
    kind: str,
    task: str,
    models: str | Path | None,
    *,
    agents: Sequence[str] | None = None,
    bins: Sequence[float] = PAPER_BINS,
    use_current_frame: bool = False,
    inputs_at_mean: bool = False,
    remember_lost: bool = False,
    current_data: NDArray[np.float64] | None = None,
    dims: Mapping[str, int] | None = None,
) -> tuple[StateEncoder, list[Model]]:
    """Build the state encoder of ``task``.

    ``cva`` needs the models; ``current`` standardizes with ``current_data``
    (rows of the agents' output columns) when given, else with the models'
    ``output_mean`` / ``output_variance`` (the identification data).  ``dims``
    keeps only the first ``dims[agent]`` elements of an agent's mu (``cva``).
    """
    if kind not in ("cva", "current"):
        raise OptionError("state", kind, ("cva", "current"),
                          f"state {kind!r} is built from log columns, not from models")
    if models is None:
        raise OptionError("models", None, "a models folder",
                          f"the {kind!r} state needs a models folder")
    ests = load_task_models(models, task, agents)
    unknown = sorted(set(dims or {}) - {e.agent for e in ests})
    if unknown:
        raise OptionError("dims", unknown, [e.agent for e in ests],
                          f"names agents {unknown} that are not in the state")
    if kind == "cva":
        encoder = CVAEncoder(ests, bins, use_current_frame, inputs_at_mean, remember_lost, dims)
        return encoder, ests
    cols = [c for e in ests for c in e.outputs]
    st = Standardizer()
    if current_data is not None:
        st.fit(current_data)
    else:
        if any(np.isnan(e.output_variance).any() for e in ests):
            raise ModelError(str(models),
                             "models lack output_mean/output_variance for the current state")
        st.mean_ = np.concatenate([np.asarray(e.output_mean) for e in ests])
        st.std_ = np.maximum(np.concatenate([np.asarray(e.output_std) for e in ests]), 1e-9)
    return CurrentEncoder(cols, st, bins, remember_lost), ests


def _common_info(
    encoder: StateEncoder, ests: Sequence[Model], **kw: Any
) -> dict[str, Any]:
    info: dict[str, Any] = {
        "agents": [e.agent for e in ests] if ests else sorted(
            {c.split(".")[1] for c in encoder.obs_columns}),
        "models": {e.agent: e.sha256 for e in ests if e.sha256},
        "cvatool_version": __version__,
    }
    info.update(kw)
    return info


def learn_online(
    task: str,
    encoder: StateEncoder,
    ests: Sequence[Model],
    *,
    episodes: int,
    seed: int | None,
    num_envs: int = 64,
    gamma: float = 0.95,
    max_hold: int = DEFAULT_MAX_HOLD,
    min_hold: int = 1,
    alpha: float | None = None,
    alpha_power: float = 0.8,
    alpha_floor: float = 0.01,
    epsilon_start: float = 1.0,
    epsilon_end: float = 0.05,
    epsilon_decay: float = 0.8,
    fallback: str = "nearest",
    refit: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> LearnResult:
    """Learn ``task`` in ``num_envs`` simulated environments seeded with ``seed``."""
    from ..sim import VecSoccerEnv

    env = VecSoccerEnv(num_envs, task=task, seed=seed)
    learner = OnlineQLearning(
        encoder, episodes=episodes, gamma=gamma, alpha=alpha, alpha_power=alpha_power,
        alpha_floor=alpha_floor, epsilon_start=epsilon_start, epsilon_end=epsilon_end,
        epsilon_decay=epsilon_decay, max_hold=max_hold, min_hold=min_hold, seed=seed,
        refit=refit,
    ).fit(env, progress)
    st = learner.stats_
    info = _common_info(
        encoder, ests, mode="online", task=task, gamma=gamma, max_hold=max_hold,
        min_hold=min_hold, refit=refit,
        alpha={"value": alpha, "power": alpha_power, "floor": alpha_floor},
        epsilon={"start": epsilon_start, "end": epsilon_end, "decay": epsilon_decay},
        seeds={"learn": seed}, episodes=st.episodes, num_envs=num_envs, fallback=fallback,
        env_steps=st.env_steps, updates=st.updates, seconds=st.seconds,
        coverage={"states": learner.table_.n_states,
                  "state_actions": int((learner.table_.visits > 0).sum()),
                  "transitions": st.updates},
    )
    return LearnResult(learner.table_, encoder, info)


def log_actions(u: NDArray[np.float64], names: Sequence[str], source: str) -> NDArray[np.int64]:
    """Action ids of logged inputs: rows of the sim's (v, phi) table, or one integer column."""
    if list(names) == ["u.v", "u.phi"]:
        match = (u[:, None, :] == SIM_ACTIONS[None]).all(axis=2)
        ok = match.any(axis=1)
        if not ok.all():
            bad = u[np.flatnonzero(~ok)[0]].tolist()
            raise LogError(source, f"input {bad} is not one of the 7 actions (v, phi)")
        return np.argmax(match, axis=1).astype(np.int64)
    if len(names) == 1:
        col = u[:, 0]
        if np.any(~np.isfinite(col)) or np.any(col != np.round(col)) or np.any(col < 0):
            raise LogError(source, f"column {names[0]} must hold action ids 0, 1, ...")
        return col.astype(np.int64)
    raise LogError(source, f"cannot map inputs {list(names)} to actions (need u.v, u.phi)")


def learn_offline(
    logs: Sequence[str | Path],
    kind: str,
    models: str | Path | None,
    *,
    task: str = "shoot",
    agents: Sequence[str] | None = None,
    bins: Sequence[float] = PAPER_BINS,
    use_current_frame: bool = False,
    inputs_at_mean: bool = False,
    remember_lost: bool = False,
    dims: Mapping[str, int] | None = None,
    gamma: float = 0.95,
    max_hold: int = DEFAULT_MAX_HOLD,
    tol: float = 1e-6,
    n_actions: int = 7,
    fallback: str = "nearest",
) -> tuple[LearnResult, OfflineQ]:
    """Offline Q from logs with ``u.*``, ``y.*``, ``reward``, ``done`` and ``episode``.

    Raises
    ------
    LogError
        A log lacks ``reward`` (or the columns the state needs), or holds inputs
        that are not actions.
    """
    from .. import io as cio

    if kind not in STATE_KINDS:
        raise OptionError("state", kind, STATE_KINDS)
    tables = []
    for path in logs:
        log = cio.read_log(path)
        if "reward" not in log.table.columns:
            raise LogError(path, "no 'reward' column: offline learning needs rewards")
        if log.table["reward"].isna().any():
            raise LogError(path, "'reward' has missing values: offline learning needs rewards")
        tables.append((str(path), log))
    ests: list[Model] = []
    if kind == "discrete":
        first = tables[0][1]
        wanted = agents or first.agents
        cols = [c for a in wanted for c in first.outputs(a)]
        encoder: StateEncoder = DiscreteEncoder(cols)
    elif kind == "current":
        cols = [c for e in load_task_models(models, task, agents) for c in e.outputs] \
            if models is not None else [c for a in task_agents(task, agents)
                                        for c in tables[0][1].outputs(a)]
        data = np.vstack([_columns(log, cols, src) for src, log in tables])
        encoder, ests = (make_encoder(kind, task, models, agents=agents, bins=bins,
                                      remember_lost=remember_lost, current_data=data)
                         if models is not None else
                         (CurrentEncoder(cols, Standardizer().fit(data), bins, remember_lost),
                          []))
    else:
        encoder, ests = make_encoder(kind, task, models, agents=agents, bins=bins,
                                     use_current_frame=use_current_frame,
                                     inputs_at_mean=inputs_at_mean,
                                     remember_lost=remember_lost, dims=dims)
    index = StateIndex(len(encoder.state_columns))
    parts: list[MacroTransitions] = []
    for src, log in tables:
        t = log.table
        y = _columns(log, list(encoder.obs_columns), src)
        in_cols = list(encoder.input_columns) or log.inputs
        u_state = _columns(log, list(encoder.input_columns), src)
        actions = log_actions(_columns(log, in_cols, src), in_cols, src)
        if np.any(actions >= n_actions):
            raise LogError(src, f"action ids must be below {n_actions}")
        episode = t["episode"].to_numpy(np.int64)
        done = t["done"].to_numpy(bool) if "done" in t.columns else np.zeros(len(t), dtype=bool)
        trunc = t["truncated"].to_numpy(bool) if "truncated" in t.columns else None
        try:
            codes = encoder.encode_log(u_state, y, episode)
        except ValueError as err:
            raise LogError(src, str(err)) from err
        ids = index.lookup(codes)
        parts.append(macro_transitions(ids, actions, t["reward"].to_numpy(float), episode, done,
                                       gamma=gamma, max_hold=max_hold, truncated=trunc))
    tr = _concat(parts)
    off = OfflineQ(n_actions, tol=tol).fit(tr, len(index))
    table = off.to_table(index)
    info = _common_info(
        encoder, ests, mode="offline", task=task if kind != "discrete" else None, gamma=gamma,
        max_hold=max_hold, alpha={"value": None, "power": 1.0, "floor": 0.0}, tol=tol,
        seeds={}, logs=[src for src, _ in tables], fallback=fallback,
        coverage=vars(off.coverage_), converged=off.converged_, sweeps=off.sweeps_,
    )
    return LearnResult(table, encoder, info), off


def _columns(log: Any, cols: Sequence[str], source: str) -> NDArray[np.float64]:
    missing = [c for c in cols if c not in log.table.columns]
    if missing:
        names = ", ".join(repr(c) for c in missing)
        raise LogError(source, f"no column {names} (the state needs it)")
    return np.asarray(log.table[list(cols)].to_numpy(dtype=float)).reshape(len(log.table), -1)


def _concat(parts: Sequence[MacroTransitions]) -> MacroTransitions:
    def cat(name: str) -> Any:
        return np.concatenate([getattr(p, name) for p in parts])

    return MacroTransitions(cat("state"), cat("action"), cat("reward"), cat("discount"),
                            cat("next_state"), cat("terminated"), cat("ticks"),
                            sum(p.dropped_tails for p in parts))

"""High-level learning entry points (what ``cvatool learn`` calls), configured by a LearnConfig.

- :func:`make_encoder`: the state of a task from a models folder (``cva``,
  ``current``).
- :func:`learn_online`: Q-learning in the simulator's batched environments.
- :func:`cvatool.rl.offline_logs.learn_offline`: the offline sweeps on macro
  transitions built from logs (in its own module).

Both return a :class:`LearnResult` that :func:`cvatool.rl.qtable.write_qtable`
stores.  Every setting comes from :class:`~cvatool.rl.config.LearnConfig`,
whose default is the tuned configuration.  The online run's seed is spread by
a ``numpy.random.SeedSequence`` into independent streams for the simulator
and for the learner's exploration.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import ModelError, OptionError
from ..ident.model import Model
from ._from_logs import log_actions
from .config import STATE_KINDS, LearnConfig
from .online import OnlineQLearning
from .qlearning import QTable
from .quantize import Standardizer
from .states import CurrentEncoder, CVAEncoder, StateEncoder
from .task_models import load_task_models

__all__ = [
    "STATE_KINDS",
    "LearnResult",
    "learn_online",
    "log_actions",
    "make_encoder",
    "online_learner",
    "spawn_seeds",
]


@dataclass
class LearnResult:
    """A learned table, its state encoder and the facts for the file's metadata.

    ``seconds`` (the wall-clock time of online learning) is kept out of
    ``info``, so that the same seed writes the same bytes; ``history`` is
    online learning's success per episode, in the order they ended (None offline).
    """

    table: QTable
    encoder: StateEncoder
    info: dict[str, Any] = field(default_factory=dict)
    seconds: float = 0.0
    history: Any = None


def spawn_seeds(seed: int | None, names: Sequence[str]) -> dict[str, int]:
    """Independent integer seeds for ``names``, spawned from ``SeedSequence(seed)``.

    With ``seed=None`` the sequence draws fresh entropy; the seeds returned
    (recorded in the Q-table's metadata) still reproduce the run.

    Examples
    --------
    >>> a = spawn_seeds(0, ["env", "learner"])
    >>> a == spawn_seeds(0, ["env", "learner"]) and a["env"] != a["learner"]
    True
    """
    children = np.random.SeedSequence(seed).spawn(len(names))
    return {
        n: int(c.generate_state(1, np.uint64)[0] >> np.uint64(1))
        for n, c in zip(names, children, strict=True)
    }


def make_encoder(
    task: str,
    models: str | Path | None,
    config: LearnConfig | None = None,
    *,
    current_data: NDArray[np.float64] | None = None,
) -> tuple[StateEncoder, list[Model]]:
    """Build the ``config.state`` encoder (``cva`` or ``current``) of ``task`` from its models.

    ``cva`` uses the models' estimators (keeping ``config.dims`` states of an
    agent); ``current`` standardizes with ``current_data`` (rows of the
    agents' output columns) when given, else with the models'
    ``output_mean`` / ``output_variance`` (the identification data).

    Raises
    ------
    OptionError
        A state built from log columns (``discrete``), no models folder, or
        ``dims`` naming an agent not in the state.
    ModelError
        A model is missing, unreadable or invalid (:func:`cvatool.io.read_model`).
    """
    cfg = config or LearnConfig()
    kind = cfg.state
    if kind not in ("cva", "current"):
        raise OptionError(
            "state",
            kind,
            ("cva", "current"),
            f"state {kind!r} is built from log columns, not from models",
        )
    if models is None:
        raise OptionError(
            "models", None, "a models folder", f"the {kind!r} state needs a models folder"
        )
    ests = load_task_models(models, task, cfg.agents_for(task))
    dims = cfg.dims_map
    unknown = sorted(set(dims) - {e.agent for e in ests})
    default_dims = LearnConfig.__dataclass_fields__["dims"].default
    if cfg.agents is None or cfg.dims == default_dims:
        # the default state or the default dims: dims of agents not in the state do not apply
        dims = {a: k for a, k in dims.items() if a not in unknown}
        unknown = []
    if unknown:
        raise OptionError(
            "dims",
            unknown,
            [e.agent for e in ests],
            f"names agents {unknown} that are not in the state",
        )
    if kind == "cva":
        encoder = CVAEncoder(
            ests, cfg.bins, cfg.use_current_frame, cfg.inputs_at_mean, cfg.remember_lost, dims
        )
        return encoder, ests
    cols = [c for e in ests for c in e.outputs]
    st = Standardizer()
    if current_data is not None:
        st.fit(current_data)
    else:
        if any(np.isnan(e.output_variance).any() for e in ests):
            raise ModelError(
                str(models), "models lack output_mean/output_variance for the current state"
            )
        st.mean_ = np.concatenate([np.asarray(e.output_mean) for e in ests])
        st.std_ = np.maximum(np.concatenate([e.output_std for e in ests]), 1e-9)
    return CurrentEncoder(cols, st, cfg.bins, cfg.remember_lost), ests


def _common_info(
    encoder: StateEncoder, ests: Sequence[Model], cfg: LearnConfig, **kw: Any
) -> dict[str, Any]:
    from .. import __version__

    info: dict[str, Any] = {
        "agents": [e.agent for e in ests]
        if ests
        else sorted({c.split(".")[1] for c in encoder.obs_columns}),
        "models": {e.agent: e.sha256 for e in ests if e.sha256},
        "cvatool_version": __version__,
        "gamma": cfg.gamma,
        "max_hold": cfg.max_hold,
        "fallback": cfg.fallback,
        "config": cfg.to_dict(),
    }
    info.update(kw)
    return info


def online_learner(
    task: str,
    encoder: StateEncoder,
    *,
    seed: int | None,
    config: LearnConfig | None = None,
    settings: Any = None,
) -> tuple[Any, OnlineQLearning, dict[str, int]]:
    """The environments and the learner, not yet fitted, that :func:`learn_online` runs.

    Returns ``(env, learner, seeds)``: ``config.num_envs`` simulated environments
    of ``task``, an :class:`OnlineQLearning` with every setting of ``config``,
    and the simulator's and exploration's seeds spawned from ``seed``.
    """
    from ..sim import VecSoccerEnv

    cfg = config or LearnConfig()
    seeds = spawn_seeds(seed, ["env", "explore"])
    env = VecSoccerEnv(cfg.num_envs, task=task, seed=seeds["env"], settings=settings)
    learner = OnlineQLearning(
        encoder,
        episodes=cfg.episodes,
        gamma=cfg.gamma,
        alpha=cfg.alpha,
        alpha_power=cfg.alpha_power,
        alpha_floor=cfg.alpha_floor,
        epsilon_start=cfg.epsilon_start,
        epsilon_end=cfg.epsilon_end,
        epsilon_decay=cfg.epsilon_decay,
        max_hold=cfg.max_hold,
        min_hold=cfg.min_hold_for(task),
        n_actions=cfg.n_actions,
        seed=seeds["explore"],
        refit=cfg.refit,
        refit_tol=cfg.refit_tol,
        n_step=cfg.n_step,
        prior_visits=cfg.prior_visits,
        trace_lambda=cfg.trace_lambda,
        plan_every=cfg.plan_every,
        sweep_budget=cfg.sweep_budget,
    )
    return env, learner, seeds


def learn_online(
    task: str,
    encoder: StateEncoder,
    models: Sequence[Model],
    *,
    seed: int | None,
    config: LearnConfig | None = None,
    progress: Callable[[int, int], None] | None = None,
    settings: Any = None,
) -> LearnResult:
    """Learn ``task`` online in ``config.num_envs`` simulated environments.

    Parameters
    ----------
    task : {"shoot", "pass"}
    encoder : StateEncoder
        The state (from :func:`make_encoder`).
    models : sequence of Model
        The models the state was built from (their sha256 go into the metadata).
    seed : int or None
        Spawns independent streams for the simulator and for exploration.
    config : LearnConfig, optional
        Default: ``LearnConfig()``, the tuned configuration.
    progress : callable, optional
        ``progress(done, total)`` episodes after each tick.
    settings : cvatool.sim.Settings, optional
        The simulator's settings (default its defaults: the task as specified).
    """
    cfg = config or LearnConfig()
    env, learner, seeds = online_learner(task, encoder, seed=seed, config=cfg, settings=settings)
    learner.fit(env, progress)
    st = learner.stats_
    info = _common_info(
        encoder,
        models,
        cfg,
        mode="online",
        task=task,
        min_hold=cfg.min_hold_for(task),
        refit=cfg.refit,
        alpha={"value": cfg.alpha, "power": cfg.alpha_power, "floor": cfg.alpha_floor},
        epsilon={"start": cfg.epsilon_start, "end": cfg.epsilon_end, "decay": cfg.epsilon_decay},
        seeds={"learn": seed, **seeds},
        episodes=st.episodes,
        num_envs=cfg.num_envs,
        env_steps=st.env_steps,
        updates=st.updates,
        coverage={
            "states": learner.table_.n_states,
            "state_actions": int((learner.table_.visits > 0).sum()),
            "transitions": st.updates,
        },
    )
    return LearnResult(learner.table_, encoder, info, seconds=st.seconds, history=st.history)

"""Offline learning from logs (what ``cvatool learn --offline`` calls), configured by a LearnConfig.

- :func:`offline_data`: the logs read, their states encoded and their held
  actions cut into semi-MDP transitions at the table's decision points.
- :func:`learn_offline`: those transitions swept to their fixed point
  (:class:`~cvatool.rl.offline.OfflineQ`), with the support and pessimism of
  the configuration.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import LogError
from ..ident.model import Model
from ._from_logs import log_columns, log_transitions, read_rewarded_logs
from .config import LearnConfig
from .learn import LearnResult, _common_info, make_encoder
from .macro import MacroTransitions, n_step
from .offline import OfflineQ
from .quantize import Standardizer, StateIndex
from .states import CurrentEncoder, DiscreteEncoder, StateEncoder
from .task_models import load_task_models, task_agents

if TYPE_CHECKING:
    from ..io.mapping import Mapping

__all__ = ["OfflineData", "learn_offline", "offline_data"]


@dataclass
class OfflineData:
    """Logs made ready for the offline sweeps: transitions, the state and the greedy policy's rules.

    ``min_hold`` is the hold rule the transitions were cut at (the table's
    greedy policy), ``support`` the task's support threshold.
    """

    transitions: MacroTransitions
    encoder: StateEncoder
    index: StateIndex
    models: list[Model]
    sources: list[str]
    min_hold: int
    support: float


def offline_data(
    logs: Sequence[str | Path],
    models: str | Path | None,
    *,
    task: str = "shoot",
    config: LearnConfig | None = None,
    mapping: Mapping | None = None,
) -> OfflineData:
    """The first step of :func:`learn_offline`: the logs read, encoded and cut into holds.

    Raises
    ------
    LogError
        As :func:`learn_offline`.
    """
    cfg = config or LearnConfig()
    kind = cfg.state
    # a discrete log names its own agents: the tasks' default states do not apply
    agents = cfg.agents if kind == "discrete" else cfg.agents_for(task)
    tables = read_rewarded_logs(logs, mapping)
    # what an error names: the log, or how many were read together
    where = tables[0][0] if len(tables) == 1 else f"{len(tables)} logs"
    ests: list[Model] = []
    if kind == "discrete":
        first = tables[0][1]
        wanted = agents or first.agents
        cols = [c for a in wanted for c in first.outputs(a)]
        encoder: StateEncoder = DiscreteEncoder(cols)
    elif kind == "current":
        cols = (
            [c for e in load_task_models(models, task, agents) for c in e.outputs]
            if models is not None
            else [c for a in task_agents(task, agents) for c in tables[0][1].outputs(a)]
        )
        data = np.vstack([log_columns(log, cols, src) for src, log in tables])
        seen = np.isfinite(data).sum(axis=0)
        if np.any(seen < 2):
            few = [c for c, k in zip(cols, seen, strict=True) if k < 2]
            raise LogError(
                where,
                f"no transition to learn from: {', '.join(few)} observed in "
                f"fewer than 2 of {data.shape[0]} row(s) (the current state "
                "standardizes each feature over the logs)",
            )
        encoder, ests = (
            make_encoder(task, models, cfg, current_data=data)
            if models is not None
            else (CurrentEncoder(cols, Standardizer().fit(data), cfg.bins, cfg.remember_lost), [])
        )
    else:
        encoder, ests = make_encoder(task, models, cfg)
    index = StateIndex(len(encoder.state_columns))
    # the holds the table's greedy policy will make (a discrete log has no task: 1 unless set)
    min_hold = cfg.min_hold_for(task) if kind != "discrete" else (cfg.min_hold or 1)
    support = cfg.support_for(task if kind != "discrete" else None)
    tr = log_transitions(tables, encoder, index, cfg, min_hold)
    if tr.state.shape[0] == 0:
        rows = sum(len(log.table) for _, log in tables)
        raise LogError(
            where,
            f"no transition to learn from in {rows} row(s): a transition "
            "needs two consecutive rows of one episode with a known state",
        )
    tr = n_step(tr, cfg.n_step)
    return OfflineData(tr, encoder, index, ests, [src for src, _ in tables], min_hold, support)


def learn_offline(
    logs: Sequence[str | Path],
    models: str | Path | None,
    *,
    task: str = "shoot",
    config: LearnConfig | None = None,
    mapping: Mapping | None = None,
) -> tuple[LearnResult, OfflineQ]:
    """Offline Q from logs with ``u.*``, ``y.*``, ``reward``, ``done`` and ``episode``.

    ``config.state`` may also be ``discrete`` (integer labels already in the
    logs' ``y.*`` columns); ``current`` without models standardizes with the
    logs themselves.  ``mapping`` reads foreign logs (ROS bags, other MCAPs;
    see :func:`cvatool.io.read_log`).

    Raises
    ------
    LogError
        A log lacks ``reward`` (or the columns the state needs), or holds inputs
        that are not actions.
    """
    cfg = config or LearnConfig()
    d = offline_data(logs, models, task=task, config=cfg, mapping=mapping)
    off = OfflineQ(
        cfg.n_actions,
        tol=cfg.tol,
        prior_visits=cfg.prior_visits,
        support=d.support,
        min_count=cfg.min_count,
        pessimism=cfg.pessimism,
    ).fit(d.transitions, len(d.index))
    table = off.to_table(d.index)
    info = _common_info(
        d.encoder,
        d.models,
        cfg,
        mode="offline",
        task=task if cfg.state != "discrete" else None,
        min_hold=d.min_hold,
        support=d.support,
        alpha={"value": None, "power": 1.0, "floor": 0.0},
        tol=cfg.tol,
        seeds={},
        logs=d.sources,
        coverage=vars(off.coverage_),
        converged=off.converged_,
        sweeps=off.sweeps_,
    )
    return LearnResult(table, d.encoder, info), off

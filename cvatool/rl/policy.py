"""Greedy policies from a Q-table, the baselines as policies, and the simulator's policy objects.

The greedy policy holds its action like the learner did: until the quantized
state changes, the hold reaches ``max_hold`` ticks, or the episode ends.  At a
decision it takes the best *seen* action of the state.  Two documented rules:

- **Stuck rule.**  When the cap is reached in the same state, the next
  decision takes the next-best seen action (2nd, 3rd, ... cycling), so that a
  state that does not change under the best action cannot hold the policy
  forever (docs/notes.md, note 13).
- **Fallback** for a state without any seen action (never visited in
  learning): ``nearest`` (default) takes the greedy action of the closest
  known state (L1 distance between cell codes; a lost element against a seen
  one counts as a distance of 3 cells); ``random`` a uniform random action;
  ``scripted`` the simulator's drive-at-the-ball script.  Fallback decisions
  are counted and reported.

:class:`GreedyPolicyFactory` is what the simulator is given to drive a robot
by a ``cvatool learn`` table (the simulator never imports this package).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import OptionError
from .config import FALLBACKS, PAPER
from .online import action_inputs_for
from .qlearning import QTable
from .quantize import LOST
from .states import StateEncoder
from .stream import StateStream

if TYPE_CHECKING:
    from .qtable import QTableFile

__all__ = [
    "FunctionPolicy",
    "GreedyPolicyFactory",
    "GreedyQPolicy",
    "Policy",
    "greedy_policy_factory",
    "sim_policies",
]

LOST_DISTANCE = 3


class Policy(Protocol):
    """A batched policy: actions for a batch, given what the environments return."""

    def reset(self, obs: NDArray[np.float64], feature_names: Sequence[str]) -> NDArray[np.int64]:
        """First actions, from the first observations (B, F)."""
        ...

    def step(
        self,
        obs: NDArray[np.float64],
        ended: NDArray[np.bool_],
        final_obs: NDArray[np.float64] | None,
    ) -> NDArray[np.int64]:
        """Next actions after a tick (``ended`` environments are in a new episode)."""
        ...


class GreedyQPolicy:
    """The greedy policy of a Q-table, with held actions, the stuck rule and a fallback.

    Parameters
    ----------
    table : QTable
    encoder : StateEncoder
        The state the table is indexed by.
    max_hold : int
        Cap on a hold (ticks).
    min_hold : int
        Ticks before a state change can end a hold (as in learning).
    fallback : {"nearest", "random", "scripted"}
        Action in a state without any seen action.
    seed : int or None
        Seed of the random fallback.
    action_inputs : array_like, (n_actions, m), optional
        Input vector of each action (the simulator's by default).
    scripted : callable, optional
        ``obs (B, F) -> actions`` for the ``scripted`` fallback.

    Attributes
    ----------
    decisions_, fallbacks_ : int
        Decisions taken, and how many of them used the fallback.
    """

    def __init__(
        self,
        table: QTable,
        encoder: StateEncoder,
        *,
        max_hold: int = PAPER.max_hold,
        min_hold: int = PAPER.min_hold_for(None),
        fallback: str = PAPER.fallback,
        seed: int | None = None,
        action_inputs: ArrayLike | None = None,
        scripted: Callable[[NDArray[np.float64]], NDArray[np.int64]] | None = None,
    ) -> None:
        if fallback not in FALLBACKS:
            raise OptionError("fallback", fallback, FALLBACKS)
        if fallback == "scripted" and scripted is None:
            raise OptionError(
                "fallback",
                fallback,
                "scripted without a scripted policy",
                "the scripted fallback needs a scripted policy",
            )
        self.table = table
        self.encoder = encoder
        self.max_hold = max_hold
        self.min_hold = min_hold
        self.fallback = fallback
        self.rng = np.random.default_rng(seed)
        self.inputs = action_inputs_for(encoder, action_inputs)
        self.scripted = scripted
        n = len(table.index)
        self._rows = table.index.rows()
        self._q = np.where(table.visits[:n] > 0, table.q[:n], -np.inf)
        self._n_seen = (table.visits[:n] > 0).sum(axis=1)
        self._known = np.flatnonzero(self._n_seen > 0)
        self._order = np.argsort(-self._q, axis=1, kind="stable")
        self.decisions_ = 0
        self.fallbacks_ = 0

    def _nearest(self, codes: NDArray[np.int32]) -> NDArray[np.int64]:
        out = np.empty(codes.shape[0], dtype=np.int64)
        rows = self._rows[self._known]
        for start in range(0, codes.shape[0], 256):
            c = codes[start : start + 256, None, :]
            lost = (c == LOST) != (rows[None] == LOST)
            dist = np.where(lost, LOST_DISTANCE, np.abs(c - rows[None])).sum(axis=2)
            out[start : start + 256] = self._known[np.argmin(dist, axis=1)]
        return out

    def _choose(
        self, codes: NDArray[np.int32], rank: NDArray[np.int64], obs: NDArray[np.float64]
    ) -> NDArray[np.int64]:
        s = self.table.index.lookup(codes, add=False)
        n_seen = np.zeros(s.size, dtype=np.int64)
        known = s >= 0
        n_seen[known] = self._n_seen[s[known]]
        need = n_seen == 0
        self.decisions_ += int(s.size)
        self.fallbacks_ += int(need.sum())
        a = np.zeros(s.size, dtype=np.int64)
        ok = ~need
        if ok.any():
            so = s[ok]
            a[ok] = self._order[so, rank[ok] % n_seen[ok]]
        if need.any():
            if self.fallback == "random" or self._known.size == 0:
                a[need] = self.rng.integers(0, self.table.n_actions, size=int(need.sum()))
            elif self.fallback == "scripted" and self.scripted is not None:
                a[need] = self.scripted(obs[need])
            else:
                near = self._nearest(codes[need])
                a[need] = self._order[near, 0]
        return a

    @classmethod
    def from_file(
        cls,
        qf: QTableFile,
        *,
        seed: int | None = None,
        scripted: Callable[[NDArray[np.float64]], NDArray[np.int64]] | None = None,
        max_hold: int | None = None,
        fallback: str | None = None,
    ) -> GreedyQPolicy:
        """The greedy policy of a Q-table file, with the holds and fallback it was learnt with.

        ``max_hold`` and ``fallback`` override the table's metadata when given.
        """
        meta = qf.metadata
        return cls(
            qf.table,
            qf.encoder,
            max_hold=max_hold or int(meta.get("max_hold", 50)),
            min_hold=int(meta.get("min_hold", 1)),
            fallback=fallback or str(meta.get("fallback", "nearest")),
            seed=seed,
            scripted=scripted,
        )

    def reset(self, obs: NDArray[np.float64], feature_names: Sequence[str]) -> NDArray[np.int64]:
        """Start every environment; return the first actions."""
        b = obs.shape[0]
        self.stream = StateStream(self.encoder, list(feature_names), b)
        self.codes = self.stream.reset(obs)
        self.start = self.codes.copy()
        self.ticks = np.zeros(b, dtype=np.int64)
        self.rank = np.zeros(b, dtype=np.int64)
        self.action = self._choose(self.codes, self.rank, obs)
        return self.action.copy()

    def step(
        self,
        obs: NDArray[np.float64],
        ended: NDArray[np.bool_],
        final_obs: NDArray[np.float64] | None,
    ) -> NDArray[np.int64]:
        """Hold, or decide where the state changed, the cap was reached or an episode ended."""
        codes, _ = self.stream.step(self.inputs[self.action], obs, ended, final_obs)
        self.ticks += 1
        changed = (codes != self.start).any(axis=1)
        capped = self.ticks >= self.max_hold
        dec = ended | (changed & (self.ticks >= self.min_hold)) | capped
        if dec.any():
            same = capped & ~changed & ~ended
            self.rank = np.where(dec, np.where(same, self.rank + 1, 0), self.rank)
            self.action[dec] = self._choose(codes[dec], self.rank[dec], obs[dec])
            self.ticks[dec] = 0
            self.start[dec] = codes[dec]
        self.codes = codes
        return self.action.copy()


class FunctionPolicy:
    """A stateless baseline ``obs (B, F) -> actions`` (the sim's scripted or random policy)."""

    def __init__(self, fn: Callable[[NDArray[np.float64]], NDArray[np.int64]]) -> None:
        self.fn = fn

    def reset(self, obs: NDArray[np.float64], feature_names: Sequence[str]) -> NDArray[np.int64]:
        """Actions for the first observations."""
        return np.asarray(self.fn(obs), dtype=np.int64)

    def step(
        self,
        obs: NDArray[np.float64],
        ended: NDArray[np.bool_],
        final_obs: NDArray[np.float64] | None,
    ) -> NDArray[np.int64]:
        """Actions for the current observations."""
        return np.asarray(self.fn(obs), dtype=np.int64)


class GreedyPolicyFactory:
    """The greedy policy of a ``cvatool learn`` Q-table, made afresh for each batch.

    What the simulator is given for ``--policy PATH`` and ``policy:PATH``
    (:class:`cvatool.sim.agents.PolicyFactory`): the table is read once, and
    each :meth:`make` returns a :class:`GreedyQPolicy` with the holds and the
    fallback the table was learnt with (the simulator's scripted policy as the
    ``scripted`` fallback).

    Raises
    ------
    ModelError
        The file is not a readable Q-table.
    """

    def __init__(self, path: str | Path) -> None:
        from .qtable import read_qtable

        self.path = str(path)
        self.file = read_qtable(path)

    def make(self, seed: int | None) -> GreedyQPolicy:
        """A new greedy policy; ``seed`` seeds its random fallback."""
        from .. import sim

        return GreedyQPolicy.from_file(self.file, seed=seed, scripted=sim.scripted_policy)

    def __str__(self) -> str:
        return self.path


def greedy_policy_factory(path: str | Path) -> GreedyPolicyFactory | None:
    """The :class:`GreedyPolicyFactory` of a ``cvatool learn`` Q-table, or None for another file.

    A file without the ``cvatool.qtable`` metadata (a table in the
    simulator's minimal form, or not a Q-table at all) gives None, so that
    the simulator reads it itself.

    Raises
    ------
    ModelError
        The file is a cvatool Q-table that cannot be read.
    """
    import pyarrow.parquet as pq

    from .qtable import QTABLE_KEY

    try:
        meta = pq.read_schema(Path(path)).metadata or {}
    except (OSError, ValueError):
        return None
    return GreedyPolicyFactory(path) if QTABLE_KEY.encode() in meta else None


def sim_policies(opponent: str | None, policy: str | None) -> tuple[Any, Any]:
    """The ``policy`` and ``opponent_policy`` arguments of :func:`cvatool.sim.run`.

    A learner ``policy`` that names a ``cvatool learn`` Q-table, and a
    ``policy:PATH`` opponent whose PATH is one, become
    :class:`GreedyPolicyFactory` objects; everything else is passed on as is.
    """
    learner: Any = policy
    if (
        policy is not None
        and policy not in ("explore", "random", "scripted", "mixed", "oracle")
        and Path(policy).is_file()
    ):
        learner = greedy_policy_factory(policy) or policy
    rival = None
    if opponent is not None and opponent.startswith("policy:"):
        rival = greedy_policy_factory(opponent[len("policy:") :])
    return learner, rival

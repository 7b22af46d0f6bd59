"""Prioritized sweeping over holds: planning on the experience's model with a backup budget.

The model is the certainty-equivalent one of every hold experienced (the
refit's, :class:`~.offline.OfflineQ`): per state-action its count ``n``, the
sum of its discounted rewards ``R`` and, per next state, the sum ``W`` of
``gamma^k`` over its non-terminal holds, so that a full backup is

    Q(s, a) <- R(s, a) / n(s, a) + sum_s' W(s, a, s') / n(s, a) V(s'),
    V(s) = max over the actions seen in s of Q(s, a).

After each real hold the state-action it came from is queued with priority
``|backup - Q|``; then up to ``budget`` backups are made, the most urgent first,
and each change of ``V(s)`` queues every predecessor ``(p, b)`` of ``s`` with
priority ``W(p, b, s) / n(p, b) |delta V(s)|`` (Moore & Atkeson, "Prioritized
sweeping: reinforcement learning with less data and less time", Machine
Learning 13, 1993; Sutton & Barto, *Reinforcement Learning*, 2nd ed., 2018,
section 8.4).  Entries below ``theta`` are not queued.  With an unlimited
budget the table reaches the model's fixed point, what ``plan_every`` computes
by full sweeps.
"""

from __future__ import annotations

import heapq
from collections import defaultdict

import numpy as np
from numpy.typing import NDArray

from ..errors import OptionError
from .config import _int_at_least
from .macro import MacroTransitions
from .qlearning import QTable


class PrioritizedSweeping:
    """The model of the holds seen so far, and its priority queue.

    Parameters
    ----------
    budget : int
        Backups per call of :meth:`sweep` (>= 1).
    theta : float
        Smallest priority queued (> 0).
    """

    def __init__(self, budget: int, theta: float = 1e-6) -> None:
        _int_at_least("sweep_budget", budget)
        if not theta > 0:
            raise OptionError("theta", theta, "a number > 0")
        self.budget = budget
        self.theta = theta
        self.count: dict[tuple[int, int], int] = defaultdict(int)
        self.reward: dict[tuple[int, int], float] = defaultdict(float)
        self.succ: dict[tuple[int, int], dict[int, float]] = defaultdict(lambda: defaultdict(float))
        self.pred: dict[int, set[tuple[int, int]]] = defaultdict(set)
        self.seen: dict[int, set[int]] = defaultdict(set)
        self.queue: list[tuple[float, int, int]] = []
        self.priority: dict[tuple[int, int], float] = {}
        self.backups_ = 0

    def observe(self, table: QTable, tr: MacroTransitions) -> None:
        """Add the holds ``tr`` to the model and queue their state-actions."""
        touched: set[tuple[int, int]] = set()
        for s, a, r, g, s2, end in zip(
            tr.state.tolist(),
            tr.action.tolist(),
            tr.reward.tolist(),
            tr.discount.tolist(),
            tr.next_state.tolist(),
            tr.terminated.tolist(),
            strict=True,
        ):
            key = (s, a)
            self.count[key] += 1
            self.reward[key] += r
            self.seen[s].add(a)
            if not end:
                self.succ[key][s2] += g
                self.pred[s2].add(key)
            touched.add(key)
        for s, a in touched:
            self._push(s, a, abs(self.backup(table.q, s, a) - table.q[s, a]))

    def value(self, q: NDArray[np.float64], s: int) -> float:
        """``V(s)``: the max of ``q`` over the actions seen in ``s`` (0 if none)."""
        acts = self.seen.get(s)
        return max(q[s, b] for b in acts) if acts else 0.0

    def backup(self, q: NDArray[np.float64], s: int, a: int) -> float:
        """The model's full backup of ``(s, a)`` on ``q``."""
        key = (s, a)
        n = self.count[key]
        boot = sum(w * self.value(q, s2) for s2, w in self.succ[key].items())
        return (self.reward[key] + boot) / n

    def sweep(self, table: QTable, budget: int | None = None) -> int:
        """Make up to ``budget`` (default: the instance's) backups, most urgent first."""
        q = table.q
        left = self.budget if budget is None else budget
        done = 0
        while self.queue and done < left:
            neg, s, a = heapq.heappop(self.queue)
            if self.priority.get((s, a)) != -neg:
                continue  # a stale entry: the pair was queued again with another priority
            del self.priority[(s, a)]
            before = self.value(q, s)
            q[s, a] = self.backup(q, s, a)
            done += 1
            change = abs(self.value(q, s) - before)
            if change > 0:
                for p, b in self.pred.get(s, ()):
                    self._push(p, b, self.succ[(p, b)][s] / self.count[(p, b)] * change)
        self.backups_ += done
        return done

    def _push(self, s: int, a: int, priority: float) -> None:
        if priority < self.theta:
            return
        key = (s, a)
        old = self.priority.get(key)
        if old is not None and old >= priority:
            return
        self.priority[key] = priority
        heapq.heappush(self.queue, (-priority, s, a))

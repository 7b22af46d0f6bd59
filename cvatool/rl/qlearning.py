"""Tabular Q-learning with the paper's Eq. (9), extended to held (macro) actions.

A macro action is one action primitive held for ``k`` ticks until the quantized
state changes (the paper's answer to the state-action deviation problem).  Its
update is Eq. (9) with the semi-MDP target (Bradtke & Duff 1995; Sutton,
Precup & Singh 1999)::

    Q(s, a) <- (1 - alpha) Q(s, a) + alpha [r^(k) + gamma^k (1 - terminated) max_a' Q(s', a')]
    r^(k) = sum_{i<k} gamma^i r_i

With ``k = 1`` this is exactly Eq. (9).  Q starts at 0 (the paper's Fig. 2).

References
----------
Watkins (1989); Bradtke & Duff, "Reinforcement learning methods for
continuous-time Markov decision problems", NIPS 7 (1995); Sutton, Precup &
Singh, "Between MDPs and semi-MDPs", Artificial Intelligence 112 (1999).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import NotFittedError
from .config import PAPER
from .quantize import StateIndex


@dataclass
class QTable:
    """Action values and visit counts over the states of a :class:`StateIndex`.

    Attributes
    ----------
    index : StateIndex
        Maps code rows to state ids (rows of ``q``).
    n_actions : int
        Number of actions (columns of ``q``).
    q : numpy.ndarray, (capacity, n_actions)
        Action values; rows beyond ``len(index)`` are unused zeros.
    visits : numpy.ndarray of int64, (capacity, n_actions)
        Updates (online) or transitions (offline) per state-action.
    """

    index: StateIndex
    n_actions: int
    q: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 0)))
    visits: NDArray[np.int64] = field(default_factory=lambda: np.zeros((0, 0), dtype=np.int64))

    def __post_init__(self) -> None:
        if self.q.shape[1:] != (self.n_actions,):
            self.q = np.zeros((0, self.n_actions))
            self.visits = np.zeros((0, self.n_actions), dtype=np.int64)

    @property
    def n_states(self) -> int:
        """Number of known states."""
        return len(self.index)

    def ensure(self) -> None:
        """Grow ``q`` and ``visits`` (doubling) to cover every state of the index."""
        need = len(self.index)
        if need <= self.q.shape[0]:
            return
        cap = max(need, 2 * self.q.shape[0], 64)
        q = np.zeros((cap, self.n_actions))
        v = np.zeros((cap, self.n_actions), dtype=np.int64)
        q[: self.q.shape[0]] = self.q
        v[: self.visits.shape[0]] = self.visits
        self.q, self.visits = q, v

    def state_ids(self, codes: ArrayLike, *, add: bool = True) -> NDArray[np.int64]:
        """Ids of the code rows (n, d); new states are added (and rows grown) when ``add``."""
        ids = self.index.lookup(codes, add=add)
        if add:
            self.ensure()
        return ids

    def greedy(
        self, states: ArrayLike, rng: np.random.Generator | None = None, *, seen_only: bool = True
    ) -> NDArray[np.int64]:
        """Greedy actions; ties broken at random (with ``rng``) or by lowest index.

        With ``seen_only`` the max runs over actions with ``visits > 0``;
        unknown states (id -1) and states without any seen action give -1.
        """
        s = np.asarray(states, dtype=np.int64)
        out = np.full(s.shape, -1, dtype=np.int64)
        ok = s >= 0
        if not ok.any():
            return out
        q = self.q[s[ok]].copy()
        if seen_only:
            seen = self.visits[s[ok]] > 0
            q[~seen] = -np.inf
        if rng is None:
            best = np.argmax(q, axis=1)
        else:  # a random one among the exact ties
            ties = q == q.max(axis=1, keepdims=True)
            best = np.argmax(ties * (1.0 + rng.random(q.shape)), axis=1)
        valid = np.isfinite(q[np.arange(q.shape[0]), best])
        res = np.where(valid, best, -1)
        out[ok] = res
        return out

    def max_q(self, states: ArrayLike) -> NDArray[np.float64]:
        """``max_a Q(s, a)`` over all actions (0 for unknown states, id -1)."""
        s = np.asarray(states, dtype=np.int64)
        out = np.zeros(s.shape)
        ok = s >= 0
        out[ok] = self.q[s[ok]].max(axis=1)
        return out


class QLearner:
    """Online tabular Q-learning on macro transitions (Eq. 9, semi-MDP target).

    Parameters
    ----------
    n_actions : int
        Number of actions (7 in the paper).
    gamma : float
        Discount per tick; a k-tick hold is discounted by ``gamma**k``.
    alpha : float or None
        Constant learning rate, or None (default) for the per-state-action
        decaying rate ``visits(s, a) ** -alpha_power`` floored at
        ``alpha_floor`` (docs/notes.md, note 13: a constant rate left the Q-values of the
        7 actions as noisy as their differences).
    alpha_power : float
        Exponent of the decaying rate (default 0.8).  1 makes Q the running
        mean of its targets, which follows the changing bootstrap targets of
        Q-learning only slowly (exponentially in 1/(1-gamma)); exponents in
        (0.5, 1) converge polynomially (Even-Dar & Mansour, "Learning rates
        for Q-learning", JMLR 5, 2003).
    alpha_floor : float
        Lower bound of the decaying learning rate (default 0.01), so that
        late changes of a non-stationary target are still followed.
    epsilon_start, epsilon_end : float
        Exploration probability of epsilon-greedy at the start and the end.
    epsilon_decay : float
        Fraction of the run (in episodes) over which epsilon falls linearly
        from ``epsilon_start`` to ``epsilon_end`` (default 0.8).

    Attributes
    ----------
    table_ : QTable
        The learned values (after :meth:`start`).
    updates_ : int
        Number of macro updates applied.
    """

    def __init__(
        self,
        n_actions: int = PAPER.n_actions,
        *,
        gamma: float = PAPER.gamma,
        alpha: float | None = None,
        alpha_power: float = PAPER.alpha_power,
        alpha_floor: float = PAPER.alpha_floor,
        epsilon_start: float = PAPER.epsilon_start,
        epsilon_end: float = PAPER.epsilon_end,
        epsilon_decay: float = PAPER.epsilon_decay,
    ) -> None:
        self.n_actions = n_actions
        self.gamma = gamma
        self.alpha = alpha
        self.alpha_power = alpha_power
        self.alpha_floor = alpha_floor
        self.epsilon_start = epsilon_start
        self.epsilon_end = epsilon_end
        self.epsilon_decay = epsilon_decay

    def start(self, n_dims: int) -> QLearner:
        """Create an empty table for code rows of length ``n_dims`` (Q = 0 everywhere)."""
        self.table_ = QTable(StateIndex(n_dims), self.n_actions)
        self.updates_ = 0
        return self

    def _table(self) -> QTable:
        if not hasattr(self, "table_"):
            raise NotFittedError("QLearner has no table: call start() or fit first")
        return self.table_

    def epsilon(self, progress: float) -> float:
        """Exploration probability at ``progress`` in [0, 1] of the run (linear decay)."""
        frac = 1.0 if self.epsilon_decay <= 0 else min(1.0, progress / self.epsilon_decay)
        return self.epsilon_start + (self.epsilon_end - self.epsilon_start) * frac

    def act(self, states: ArrayLike, rng: np.random.Generator, epsilon: float) -> NDArray[np.int64]:
        """Epsilon-greedy actions (greedy over all actions, ties at random)."""
        table = self._table()
        s = np.asarray(states, dtype=np.int64)
        greedy = table.greedy(s, rng, seen_only=False)
        explore = rng.random(s.shape) < epsilon
        random_a = rng.integers(0, self.n_actions, size=s.shape)
        return np.where(explore | (greedy < 0), random_a, greedy)

    def rate(self, visits: NDArray[np.int64]) -> NDArray[np.float64]:
        """The learning rate of state-actions after ``visits`` updates (each >= 1).

        ``alpha`` when constant, else ``visits ** -alpha_power`` floored at ``alpha_floor``.
        """
        if self.alpha is None:
            out: NDArray[np.float64] = np.maximum(visits**-self.alpha_power, self.alpha_floor)
            return out
        return np.full(np.shape(visits), self.alpha)

    def update(
        self,
        states: ArrayLike,
        actions: ArrayLike,
        reward_k: ArrayLike,
        discount_k: ArrayLike,
        next_states: ArrayLike,
        terminated: ArrayLike,
    ) -> None:
        """Apply Eq. (9) with the semi-MDP target to a batch of macro transitions.

        Parameters
        ----------
        states, actions : array_like of int, (B,)
            Where each hold started and the held action.
        reward_k : array_like, (B,)
            ``r^(k) = sum_i gamma^i r_i`` over the hold.
        discount_k : array_like, (B,)
            ``gamma^k`` for a hold of ``k`` ticks.
        next_states : array_like of int, (B,)
            State ids where the hold ended.
        terminated : array_like of bool, (B,)
            The episode ended by the task (no bootstrap); a truncated one bootstraps.

        Notes
        -----
        Transitions of the same state-action within one batch are applied one
        after the other (as a sequential learner would).
        """
        table = self._table()
        s = np.asarray(states, dtype=np.int64)
        a = np.asarray(actions, dtype=np.int64)
        rk = np.asarray(reward_k, dtype=float)
        dk = np.asarray(discount_k, dtype=float)
        s2 = np.asarray(next_states, dtype=np.int64)
        term = np.asarray(terminated, dtype=bool)
        todo = np.arange(s.size)
        while todo.size:
            sa = s[todo] * self.n_actions + a[todo]
            _, first = np.unique(sa, return_index=True)
            now = todo[first]
            todo = np.delete(todo, first)
            si, ai = s[now], a[now]
            # Semi-MDP target (Bradtke & Duff 1995; Sutton, Precup & Singh 1999):
            # r^(k) + gamma^k (1 - terminated) max_a' Q(s', a'); k = 1 gives Eq. (9).
            target = rk[now] + dk[now] * np.where(term[now], 0.0, table.max_q(s2[now]))
            table.visits[si, ai] += 1
            alpha = self.rate(table.visits[si, ai])
            # Eq. (9): Q <- (1 - alpha) Q + alpha * target
            table.q[si, ai] += alpha * (target - table.q[si, ai])
            self.updates_ += int(now.size)

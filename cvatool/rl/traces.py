"""Eligibility traces over holds: Watkins's Q(lambda) for the batched online learner.

Each environment keeps the state-actions of its recent holds with a weight
``e``.  When a hold of ``k`` ticks from ``(s, a)`` ends in ``s'``::

    delta = r^(k) + gamma^k (1 - terminated) max_a' Q(s', a') - Q(s, a)
    e(s, a) = 1                                  (replacing traces)
    Q(x, b) <- Q(x, b) + alpha(x, b) delta e(x, b)   for every traced (x, b)
    e <- gamma^k lambda e

and the traces are cut (set to 0) when the next action is not the greedy one,
or the episode ends (Watkins 1989; Sutton & Barto, *Reinforcement Learning*,
2nd ed., 2018, section 12.10; replacing traces: Singh & Sutton 1996; over
semi-MDP holds the decay per hold is ``gamma^k lambda``).  ``lambda = 0`` is
the one-step update of :class:`~.qlearning.QLearner`.

Batches: the environments that decide at the same tick update one table.
Their deltas are computed from the same Q, and an entry traced by several of
them moves by ``alpha`` times the mean of their ``delta e`` (a mean over the
batch, so that many environments in one state do not add up many steps of
size ``alpha``).  The rate ``alpha(x, b)`` is the learner's: constant, or
``visits(x, b) ** -alpha_power`` floored at ``alpha_floor``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..errors import OptionError
from .macro import MacroTransitions
from .qlearning import QLearner

DEFAULT_LENGTH = 32
"""Holds kept per environment; older ones have weight ``(gamma^k lambda)^32`` or less."""


class WatkinsTraces:
    """The traces of ``num_envs`` environments, ``length`` holds each.

    Parameters
    ----------
    num_envs : int
    lam : float
        lambda in [0, 1].
    length : int
        The most recent holds kept per environment.
    """

    def __init__(self, num_envs: int, lam: float, length: int = DEFAULT_LENGTH) -> None:
        if not 0.0 <= lam <= 1.0:
            raise OptionError("trace_lambda", lam, "a number in [0, 1]")
        if length < 1:
            raise OptionError("trace_length", length, "an integer >= 1")
        self.lam = lam
        self.state = np.full((num_envs, length), -1, dtype=np.int64)
        self.action = np.zeros((num_envs, length), dtype=np.int64)
        self.weight = np.zeros((num_envs, length))

    def update(self, learner: QLearner, envs: NDArray[np.int64], tr: MacroTransitions) -> None:
        """Apply the finished holds ``tr`` of environments ``envs`` (in that order) to Q."""
        table = learner.table_
        s, a = tr.state, tr.action
        st, ac, w = self.state[envs], self.action[envs], self.weight[envs]
        w[(st == s[:, None]) & (ac == a[:, None])] = 0.0  # replacing: (s, a) restarts at 1
        st = np.concatenate([s[:, None], st[:, :-1]], axis=1)
        ac = np.concatenate([a[:, None], ac[:, :-1]], axis=1)
        w = np.concatenate([np.ones((len(envs), 1)), w[:, :-1]], axis=1)
        boot = np.where(tr.terminated, 0.0, table.max_q(tr.next_state))
        delta = tr.reward + tr.discount * boot - table.q[s, a]
        np.add.at(table.visits, (s, a), 1)
        live = (w > 0) & (st >= 0)
        flat = st[live] * learner.n_actions + ac[live]
        step = (delta[:, None] * w)[live]
        keys, inverse = np.unique(flat, return_inverse=True)
        mean = np.bincount(inverse, weights=step) / np.bincount(inverse)
        xs, bs = keys // learner.n_actions, keys % learner.n_actions
        table.q[xs, bs] += learner.rate(np.maximum(table.visits[xs, bs], 1)) * mean
        learner.updates_ += int(len(envs))
        self.state[envs], self.action[envs] = st, ac
        self.weight[envs] = w * (tr.discount * self.lam)[:, None]

    def cut(self, envs: NDArray[np.int64]) -> None:
        """Forget the traces of ``envs`` (an exploratory action, or a new episode)."""
        self.weight[envs] = 0.0

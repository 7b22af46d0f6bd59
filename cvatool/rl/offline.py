"""Offline tabular Q from stored transitions: vectorised sweeps to a fixed point.

Given macro transitions ``(s, a, r^(k), gamma^k, s', terminated)`` from logs,
each sweep applies, to every seen state-action at once, the average over its
transitions of the semi-MDP target (Eq. 9 with ``alpha = 1/visits``, which
makes Q the sample mean of the targets; Bradtke & Duff 1995):

    Q(s, a) <- mean_{transitions of (s, a)} [r^(k) + gamma^k (1 - terminated) V(s')],
    V(s) = max over the actions *seen* in s of Q(s, a).

The max never lets an action never tried in a state win with a free zero.
With ``support = tau > 0`` it runs only over the actions the data supports,
the tabular form of discrete BCQ (Fujimoto, Conti, Ghavamzadeh & Pineau
2019, "Benchmarking Batch Deep Reinforcement Learning Algorithms",
arXiv:1910.01708): with the behaviour policy estimated by the visit counts,
``pi_b(a|s) = n(s, a) / n(s)``, an action is eligible in ``s`` when

    pi_b(a|s) / max_a' pi_b(a'|s) = n(s, a) / max_a' n(s, a') >= tau,

so the most taken action always is, and a rarely taken one with a few lucky
holds cannot win the state.  The greedy policy of the table is restricted to
the same actions (:meth:`OfflineQ.to_table` keeps the visits of the eligible
ones only).

Two more rules, off by default (docs/learning-experiments.md, round 7):
``min_count = N`` keeps out of the max and the policy every action taken
fewer than N times in a state, unless it is the state's most taken (the
count rule of SPIBB's bootstrapped set, Laroche, Trichelair & Tachet des
Combes 2019, "Safe Policy Improvement with Baseline Bootstrapping", here
deterministic: the rest of the policy stays greedy); ``pessimism = c``
subtracts ``c / sqrt(n(s, a))`` from every backup, the bonus of pessimistic
value iteration (Jin, Yang & Wang 2021, "Is Pessimism Provably Efficient for
Offline RL?") with its log factor folded into ``c`` and without its clip at 0:

    Q(s, a) <- mean[r^(k) + gamma^k (1 - terminated) V(s')] - c / sqrt(n(s, a)).

Both relax as the data grows, where ``support``'s best threshold falls.  A
next state in which no action was ever taken has ``V = 0`` (the fallback;
counted in :attr:`Coverage.dead_ends`).  Sweeps stop when the largest change
is below ``tol``.  Each sweep is two ``numpy`` reductions over the distinct
``(s, a, s')`` groups (``np.bincount`` and ``np.maximum.reduceat``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..errors import NotFittedError
from .config import PAPER
from .macro import MacroTransitions
from .qlearning import QTable
from .quantize import StateIndex


@dataclass(frozen=True)
class Coverage:
    """What the data covers.

    Attributes
    ----------
    states : int
        States in which at least one action was taken.
    state_actions : int
        Distinct (state, action) pairs seen.
    transitions : int
        Macro transitions used.
    dead_ends : int
        Next states in which no action was ever taken (their ``V`` is 0).
    dropped_tails : int
        Final holds without a successor (left out).
    eligible_state_actions : int
        State-actions inside the support (all of ``state_actions`` when
        ``support`` is 0).
    """

    states: int
    state_actions: int
    transitions: int
    dead_ends: int
    dropped_tails: int
    eligible_state_actions: int = 0


class OfflineQ:
    """Offline Q by synchronous sweeps over macro transitions.

    Parameters
    ----------
    n_actions : int
        Number of actions.
    tol : float
        Stop when the largest change of Q in a sweep is below this.
    max_sweeps : int
        Give up after this many sweeps (``converged_`` is then False).
    prior_visits : float
        Pseudo-transitions of value 0 added to every state-action's mean:
        ``Q = sum of targets / (visits + prior_visits)``, so that a rarely tried
        action cannot win a state on a lucky sample (0: the plain mean).
    support : float
        The support threshold ``tau`` in [0, 1] (discrete BCQ, module
        docstring): only actions taken in a state at least ``tau`` times as
        often as its most taken one enter ``V``'s max and the greedy policy
        (0: every seen action, 1: the most taken ones only).
    min_count : int
        Only actions taken at least this many times in a state, or its most
        taken one, enter ``V``'s max and the policy (0: off); and-ed with ``support``.
    pessimism : float
        ``c`` of the penalty ``c / sqrt(n(s, a))`` in every backup (0: off).

    Attributes
    ----------
    q_ : numpy.ndarray, (n_states, n_actions)
        Action values; 0 where the action was never seen (see ``visits_``).
    visits_ : numpy.ndarray of int64, (n_states, n_actions)
        Transitions per state-action.
    eligible_ : numpy.ndarray of bool, (n_states, n_actions)
        The state-actions inside the support (``visits_ > 0`` when ``support`` is 0).
    sweeps_ : int
    delta_ : float
        Largest change in the last sweep.
    converged_ : bool
    coverage_ : Coverage
    sweep_seconds_ : float
        Mean wall time of one sweep.
    """

    def __init__(
        self,
        n_actions: int = PAPER.n_actions,
        *,
        tol: float = PAPER.tol,
        max_sweeps: int = 100_000,
        prior_visits: float = 0.0,
        support: float = 0.0,
        min_count: int = 0,
        pessimism: float = 0.0,
    ) -> None:
        if not 0.0 <= support <= 1.0:
            raise ValueError(f"support must be in [0, 1], got {support}")
        if min_count < 0:
            raise ValueError(f"min_count must be >= 0, got {min_count}")
        if not 0.0 <= pessimism < math.inf:
            raise ValueError(f"pessimism must be >= 0, got {pessimism}")
        self.n_actions = n_actions
        self.tol = tol
        self.max_sweeps = max_sweeps
        self.prior_visits = prior_visits
        self.support = support
        self.min_count = min_count
        self.pessimism = pessimism

    def fit(self, tr: MacroTransitions, n_states: int | None = None) -> OfflineQ:
        """Sweep to the fixed point on ``tr``; ``n_states`` defaults to the largest id + 1."""
        a_n = self.n_actions
        s, a, s2 = tr.state, tr.action, tr.next_state
        if np.any(a < 0) or np.any(a >= a_n):
            raise ValueError(f"actions must be in 0..{a_n - 1}")
        ns = int(
            n_states
            if n_states is not None
            else max(int(s.max(initial=-1)), int(s2.max(initial=-1))) + 1
        )
        sa_u, sa_idx, counts = np.unique(s * a_n + a, return_inverse=True, return_counts=True)
        sa_idx = sa_idx.ravel()
        n_sa = sa_u.size
        sa_state = sa_u // a_n
        # groups of state-actions per state, for the max over *seen* actions
        st_first = (
            np.flatnonzero(np.r_[True, sa_state[1:] != sa_state[:-1]])
            if n_sa
            else np.zeros(0, dtype=np.int64)
        )
        acting = sa_state[st_first]
        # discrete BCQ: n(s, a) / max_a' n(s, a') >= support (every seen action at 0)
        most = np.maximum.reduceat(counts, st_first) if n_sa else np.zeros(0, dtype=np.int64)
        st_of_sa = np.cumsum(np.r_[False, sa_state[1:] != sa_state[:-1]]) if n_sa else sa_state
        eligible = counts >= self.support * most[st_of_sa]
        # count-based support (SPIBB's N_wedge): the most taken action, or at least min_count
        eligible &= (counts >= self.min_count) | (counts == most[st_of_sa])
        # mean reward per state-action, and bootstrap weights grouped by (sa, s')
        denom = np.maximum(counts, 1) + self.prior_visits
        r_bar = np.bincount(sa_idx, weights=tr.reward, minlength=n_sa) / denom
        # pessimism (PEVI): a penalty c / sqrt(n(s, a)) in every backup
        r_bar = r_bar - self.pessimism / np.sqrt(np.maximum(counts, 1))
        w = np.where(tr.terminated, 0.0, tr.discount) / denom[sa_idx]
        keep = w != 0
        grp, g_idx = np.unique(
            sa_idx[keep].astype(np.int64) * max(ns, 1) + s2[keep], return_inverse=True
        )
        g_sa = grp // max(ns, 1)
        g_next = grp % max(ns, 1)
        g_w = np.bincount(g_idx.ravel(), weights=w[keep], minlength=grp.size)
        v = np.zeros(max(ns, 1))
        q = r_bar.copy()
        delta = np.inf
        sweeps = 0
        t0 = time.perf_counter()
        while sweeps < self.max_sweeps:
            v[acting] = (
                np.maximum.reduceat(np.where(eligible, q, -np.inf), st_first) if n_sa else 0.0
            )
            # Eq. (9) with 1/visits averaging, semi-MDP target r^(k) + gamma^k V(s')
            q_new = r_bar + np.bincount(g_sa, weights=g_w * v[g_next], minlength=n_sa)
            delta = float(np.max(np.abs(q_new - q))) if n_sa else 0.0
            q = q_new
            sweeps += 1
            if delta < self.tol:
                break
        elapsed = time.perf_counter() - t0
        self.q_ = np.zeros((ns, a_n))
        self.visits_ = np.zeros((ns, a_n), dtype=np.int64)
        self.q_[sa_state, sa_u % a_n] = q
        self.visits_[sa_state, sa_u % a_n] = counts
        self.eligible_ = np.zeros((ns, a_n), dtype=bool)
        self.eligible_[sa_state, sa_u % a_n] = eligible
        self.sweeps_ = sweeps
        self.delta_ = delta
        self.converged_ = bool(delta < self.tol)
        self.sweep_seconds_ = elapsed / max(sweeps, 1)
        reached = np.unique(s2[~tr.terminated])
        has_action = np.zeros(max(ns, 1), dtype=bool)
        has_action[acting] = True
        self.coverage_ = Coverage(
            states=int(acting.size),
            state_actions=int(n_sa),
            transitions=len(tr),
            dead_ends=int((~has_action[reached]).sum()),
            dropped_tails=tr.dropped_tails,
            eligible_state_actions=int(eligible.sum()),
        )
        return self

    def to_table(self, index: StateIndex) -> QTable:
        """The result as a :class:`QTable` over ``index`` (ids must match those of the fit).

        Only the eligible state-actions keep their visits (the others get 0, so
        that the greedy policy and the written file hold the supported actions
        only; with ``support`` 0 every seen one).
        """
        if not hasattr(self, "q_"):
            raise NotFittedError("OfflineQ is not fitted: call fit() first")
        n = len(index)
        q: NDArray[np.float64] = np.zeros((n, self.n_actions))
        v: NDArray[np.int64] = np.zeros((n, self.n_actions), dtype=np.int64)
        k = min(n, self.q_.shape[0])
        q[:k] = self.q_[:k]
        v[:k] = np.where(self.eligible_[:k], self.visits_[:k], 0)
        return QTable(index, self.n_actions, q, v)

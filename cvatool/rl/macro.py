"""Action persistence: macro actions held until the quantized state changes.

The paper ("Action and State spaces", after Asada et al. 1995) keeps one action
primitive until the current state changes, and only then updates Q.  A hold of
``k`` ticks is one semi-MDP transition (Bradtke & Duff 1995; Sutton, Precup &
Singh 1999) with

    r^(k) = sum_{i=0}^{k-1} gamma^i r_i,     discount gamma^k.

A hold also ends when it reaches ``max_hold`` ticks (a decision point in the
same state, so that a state that never changes cannot keep one action
forever), or when the episode ends: *terminated* (the task ended: no
bootstrap) or *truncated* (time limit: bootstrap from the last state).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import OptionError
from .config import INTERRUPTED, PAPER

DEFAULT_MAX_HOLD = PAPER.max_hold
"""Default cap on a hold, in ticks (from :mod:`cvatool.rl.config`)."""


@dataclass(frozen=True)
class MacroTransitions:
    """A batch of semi-MDP transitions ``(s, a, r^(k), gamma^k, s', terminated)``.

    Attributes
    ----------
    state, action : numpy.ndarray of int64, (N,)
        State id where the hold started and the held action.
    reward : numpy.ndarray, (N,)
        Discounted reward over the hold, ``r^(k)``.
    discount : numpy.ndarray, (N,)
        ``gamma**k``.
    next_state : numpy.ndarray of int64, (N,)
        State id where the hold ended (meaningless where ``terminated``).
    terminated : numpy.ndarray of bool, (N,)
        The task ended at the end of the hold: no bootstrap.
    ticks : numpy.ndarray of int64, (N,)
        Hold length ``k``.
    dropped_tails : int
        Holds at the end of an episode without a successor state (the log
        ends, or the episode was cut without ``done``): not usable, left out.
    following : numpy.ndarray of int64, (N,), optional
        Index of the hold that came next in the same episode, -1 where none
        (the episode ended, or the next hold was left out); what
        :func:`n_step` follows.
    """

    state: NDArray[np.int64]
    action: NDArray[np.int64]
    reward: NDArray[np.float64]
    discount: NDArray[np.float64]
    next_state: NDArray[np.int64]
    terminated: NDArray[np.bool_]
    ticks: NDArray[np.int64]
    dropped_tails: int = 0
    following: NDArray[np.int64] | None = None

    def __len__(self) -> int:
        return int(self.state.size)

    def take(self, idx: ArrayLike) -> MacroTransitions:
        """The transitions at ``idx`` (a permutation or a subset; the links are dropped)."""
        i = np.asarray(idx)
        return MacroTransitions(
            self.state[i],
            self.action[i],
            self.reward[i],
            self.discount[i],
            self.next_state[i],
            self.terminated[i],
            self.ticks[i],
            self.dropped_tails,
        )


def n_step(tr: MacroTransitions, n: int) -> MacroTransitions:
    """n-step macro transitions: each hold followed by up to ``n - 1`` holds of its episode.

    The target of a hold becomes the n-step semi-MDP return of the holds
    actually taken after it (Sutton & Barto 2018, sec. 7.1, with each step a
    hold: Bradtke & Duff 1995)::

        r_1^(k1) + gamma^k1 r_2^(k2) + ... + gamma^(k1+...+k_{n-1}) r_n^(kn)
            + gamma^(k1+...+kn) (1 - terminated) max_a Q(s_n, a)

    stopping early where the episode ends (terminated: no bootstrap;
    truncated or the log's end: bootstrap from the last state).  The holds
    in between are the behaviour's (uncorrected n-step Q-learning); ``n = 1``
    returns ``tr`` itself.

    Raises
    ------
    OptionError
        ``n`` below 1, or ``tr`` without the links (``following``) and ``n > 1``.
    """
    if n < 1:
        raise OptionError("n_step", n, "an integer >= 1")
    if n == 1:
        return tr
    if tr.following is None:
        raise OptionError("n_step", n, "1 for transitions without their episode's order")
    nxt = tr.following
    reward, disc = tr.reward.copy(), tr.discount.copy()
    s2, term, ticks = tr.next_state.copy(), tr.terminated.copy(), tr.ticks.copy()
    cur = nxt.copy()
    for _ in range(n - 1):
        go = (cur >= 0) & ~term
        if not go.any():
            break
        i = cur[go]
        reward[go] += disc[go] * tr.reward[i]
        disc[go] *= tr.discount[i]
        s2[go], term[go], ticks[go] = tr.next_state[i], tr.terminated[i], ticks[go] + tr.ticks[i]
        cur = np.where(go, nxt[np.maximum(cur, 0)], -1)
    return MacroTransitions(
        tr.state, tr.action, reward, disc, s2, term, ticks, tr.dropped_tails, tr.following
    )


def macro_transitions(
    states: ArrayLike,
    actions: ArrayLike,
    rewards: ArrayLike,
    episode: ArrayLike,
    done: ArrayLike,
    *,
    gamma: float,
    max_hold: int = DEFAULT_MAX_HOLD,
    truncated: ArrayLike | None = None,
    min_hold: int = 1,
    interrupted: str = "keep",
) -> MacroTransitions:
    """Cut a logged trajectory into macro transitions.

    A hold starts at row ``t`` when the episode starts, the previous row was
    ``done``, the action changes, or the state changes; a hold longer than
    ``max_hold`` rows is cut into pieces of ``max_hold`` (each a decision point).
    A hold cut by a logged action change ends in its own state (an interrupted
    option, Sutton, Precup & Singh 1999, sec. 5).

    ``min_hold`` and ``interrupted`` cut the log at the decision points of
    the greedy policy that will run the table (:class:`MacroBatch`,
    :class:`cvatool.rl.policy.GreedyQPolicy`): a state change ends a hold only
    once it has lasted ``min_hold`` rows, and is measured against the state
    the hold started in.  A hold the logged behaviour interrupted (its action
    changed before such a decision point) is kept (``"keep"``) or left out
    (``"drop"``: only holds the policy itself could have made are learnt
    from; counted in ``dropped_tails``).  ``min_hold = 1`` with ``"keep"`` is
    the vectorised rule above; the others take one pass over the rows.

    Parameters
    ----------
    states : array_like of int, (T,)
        State id seen when the row's action was chosen.
    actions : array_like of int, (T,)
        Action id of each row.
    rewards : array_like of float, (T,)
        Reward received after the row's action.
    episode : array_like of int, (T,)
        Episode id of each row (rows of one episode contiguous, in time order).
    done : array_like of bool, (T,)
        The episode ended after this row (taken as *terminated* unless
        ``truncated`` says otherwise).
    gamma : float
        Discount per row.
    max_hold : int
        Cap on a hold, in rows.
    truncated : array_like of bool, (T,), optional
        Rows where ``done`` is a time limit: the last observation is not in
        the log, so such a final hold cannot bootstrap and is dropped.

    Returns
    -------
    MacroTransitions
    """
    if interrupted not in INTERRUPTED:
        raise OptionError("interrupted", interrupted, INTERRUPTED)
    s = np.asarray(states, dtype=np.int64)
    a = np.asarray(actions, dtype=np.int64)
    r = np.asarray(rewards, dtype=float)
    ep = np.asarray(episode, dtype=np.int64)
    dn = np.asarray(done, dtype=bool)
    tr = np.zeros_like(dn) if truncated is None else np.asarray(truncated, dtype=bool)
    n = s.size
    if not (a.size == r.size == ep.size == dn.size == tr.size == n):
        raise ValueError("states, actions, rewards, episode and done must have the same length")
    if max_hold < 1:
        raise OptionError("max_hold", max_hold, "an integer >= 1")
    if not 1 <= min_hold <= max_hold:
        raise OptionError("min_hold", min_hold, f"an integer in 1..max_hold ({max_hold})")
    empty_i = np.zeros(0, dtype=np.int64)
    if n == 0:
        return MacroTransitions(
            empty_i, empty_i, np.zeros(0), np.zeros(0), empty_i, np.zeros(0, dtype=bool), empty_i
        )
    cut_off = np.zeros(0, dtype=bool)
    if min_hold == 1 and interrupted == "keep":
        chunk_start = _change_points(s, a, ep, dn, max_hold)
    else:
        chunk_start, cut = _decision_points(s, a, ep, dn, min_hold, max_hold)
        cut_off = cut[chunk_start] if interrupted == "drop" else cut_off
    chunk_id = np.cumsum(chunk_start) - 1
    first = np.flatnonzero(chunk_start)
    last = np.append(first[1:] - 1, n - 1)
    offset = np.arange(n) - first[chunk_id]
    # r^(k) = sum_i gamma^i r_i over each hold (semi-MDP reward, Bradtke & Duff 1995)
    reward_k = np.bincount(chunk_id, weights=r * gamma**offset, minlength=first.size)
    ticks = last - first + 1
    term = dn[last] & ~tr[last]
    nxt = last + 1
    has_next = (nxt < n) & ~dn[last]
    has_next[has_next] &= ep[nxt[has_next]] == ep[last[has_next]]
    keep = term | has_next
    if cut_off.size:
        keep &= ~cut_off
    next_state = np.where(has_next, s[np.minimum(nxt, n - 1)], s[first])
    # the hold after each kept one, in the kept numbering (-1: none, or it was left out)
    kept_pos = np.cumsum(keep) - 1
    succ_ok = has_next & np.r_[keep[1:], False]
    following = np.where(
        succ_ok, kept_pos[np.minimum(np.arange(first.size) + 1, first.size - 1)], -1
    )
    return MacroTransitions(
        state=s[first][keep],
        action=a[first][keep],
        reward=reward_k[keep],
        discount=(gamma ** ticks.astype(float))[keep],
        next_state=next_state[keep],
        terminated=term[keep],
        ticks=ticks[keep],
        dropped_tails=int((~keep).sum()),
        following=following[keep].astype(np.int64),
    )


def _change_points(
    s: NDArray[np.int64],
    a: NDArray[np.int64],
    ep: NDArray[np.int64],
    dn: NDArray[np.bool_],
    max_hold: int,
) -> NDArray[np.bool_]:
    """Rows where a hold starts: a new episode, an action or state change, or ``max_hold`` rows."""
    n = s.size
    starts = np.ones(n, dtype=bool)
    starts[1:] = (ep[1:] != ep[:-1]) | dn[:-1] | (a[1:] != a[:-1]) | (s[1:] != s[:-1])
    run_start = np.flatnonzero(starts)
    run_id = np.cumsum(starts) - 1
    pos = np.arange(n) - run_start[run_id]
    out: NDArray[np.bool_] = pos % max_hold == 0
    return out


def _decision_points(
    s: NDArray[np.int64],
    a: NDArray[np.int64],
    ep: NDArray[np.int64],
    dn: NDArray[np.bool_],
    min_hold: int,
    max_hold: int,
) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """Rows where a hold starts under the policy's rule, and (at those rows) the interrupted ones.

    One pass (a hold's end depends on where it started): at row ``t`` of a
    hold started at ``t0``, the policy decides when the episode started anew,
    ``t - t0 >= min_hold`` and the state differs from ``s[t0]``, or
    ``t - t0 >= max_hold``; else a logged action change ends the hold early
    (``interrupted`` at ``t0``).
    """
    n = s.size
    starts = np.zeros(n, dtype=bool)
    cut = np.zeros(n, dtype=bool)
    sl, al, el, dl = s.tolist(), a.tolist(), ep.tolist(), dn.tolist()
    t0 = 0
    starts[0] = True
    for t in range(1, n):
        held = t - t0
        if el[t] != el[t - 1] or dl[t - 1]:
            pass
        elif (held >= min_hold and sl[t] != sl[t0]) or held >= max_hold:
            pass
        elif al[t] != al[t - 1]:
            cut[t0] = True
        else:
            continue
        starts[t] = True
        t0 = t
    return starts, cut


class MacroBatch:
    """Per-environment bookkeeping of the current hold, for batched online learning.

    Parameters
    ----------
    num_envs : int
        Batch size ``B``.
    gamma : float
        Discount per tick.
    max_hold : int
        Cap on a hold, in ticks.
    min_hold : int
        A state change ends a hold only after this many ticks (1: the paper's
        rule).  Longer minimum holds make each decision matter more than the
        noise of the values when the state flickers at a bin edge.
    """

    def __init__(
        self,
        num_envs: int,
        gamma: float,
        max_hold: int = DEFAULT_MAX_HOLD,
        min_hold: int = PAPER.min_hold_for(None),
    ) -> None:
        if not 1 <= min_hold <= max_hold:
            raise OptionError("min_hold", min_hold, f"an integer in 1..max_hold ({max_hold})")
        self.gamma = gamma
        self.max_hold = max_hold
        self.min_hold = min_hold
        self.state = np.zeros(num_envs, dtype=np.int64)
        self.action = np.zeros(num_envs, dtype=np.int64)
        self.reward = np.zeros(num_envs)
        self.discount = np.ones(num_envs)
        self.ticks = np.zeros(num_envs, dtype=np.int64)

    def begin(self, mask: ArrayLike, states: ArrayLike, actions: ArrayLike) -> None:
        """Start a new hold of ``actions`` in ``states`` for the environments in ``mask``."""
        m = np.asarray(mask, dtype=bool)
        self.state[m] = np.asarray(states)[m] if np.ndim(states) else states
        self.action[m] = np.asarray(actions)[m] if np.ndim(actions) else actions
        self.reward[m] = 0.0
        self.discount[m] = 1.0
        self.ticks[m] = 0

    def accumulate(self, rewards: ArrayLike) -> None:
        """Add one tick's rewards: ``r^(k) += gamma^k r``, then ``gamma^k *= gamma``."""
        self.reward += self.discount * np.asarray(rewards, dtype=float)
        self.discount *= self.gamma
        self.ticks += 1

    def decisions(self, next_states: ArrayLike, ended: ArrayLike) -> NDArray[np.bool_]:
        """Environments whose hold ends now: episode ended, state changed, or cap reached."""
        s2 = np.asarray(next_states, dtype=np.int64)
        changed = (s2 != self.state) & (self.ticks >= self.min_hold)
        out: NDArray[np.bool_] = (
            np.asarray(ended, dtype=bool) | changed | (self.ticks >= self.max_hold)
        )
        return out

    def transitions(
        self, mask: ArrayLike, next_states: ArrayLike, terminated: ArrayLike
    ) -> MacroTransitions:
        """The finished holds of the environments in ``mask`` as macro transitions."""
        m = np.asarray(mask, dtype=bool)
        return MacroTransitions(
            state=self.state[m].copy(),
            action=self.action[m].copy(),
            reward=self.reward[m].copy(),
            discount=self.discount[m].copy(),
            next_state=np.asarray(next_states, dtype=np.int64)[m],
            terminated=np.asarray(terminated, dtype=bool)[m],
            ticks=self.ticks[m].copy(),
        )

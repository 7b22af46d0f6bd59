"""Greedy policies from a Q-table, baselines, and their evaluation in batched environments.

The greedy policy holds its action like the learner did: until the quantized
state changes, the hold reaches ``max_hold`` ticks, or the episode ends.  At a
decision it takes the best *seen* action of the state.  Two documented rules:

- **Stuck rule.**  When the cap is reached in the same state, the next
  decision takes the next-best seen action (2nd, 3rd, ... cycling), so that a
  state that does not change under the best action cannot hold the policy
  forever (NOTES.md 13).
- **Fallback** for a state without any seen action (never visited in
  learning): ``nearest`` (default) takes the greedy action of the closest
  known state (L1 distance between cell codes; a lost element against a seen
  one counts as a distance of 3 cells); ``random`` a uniform random action;
  ``scripted`` the simulator's drive-at-the-ball script.  Fallback decisions
  are counted and reported.

Success = an episode with a positive reward (the goal in ``shoot``, the hit
partner in ``pass``); the rate comes with a 95 % Wilson score interval.
Every environment of the batch runs a fixed quota of episodes so that short
(successful) episodes are not over-counted.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import ModelError, OptionError
from .config import FALLBACKS, PAPER
from .online import VecEnv, action_inputs_for
from .qlearning import QTable
from .quantize import LOST
from .states import StateEncoder, StateStream

if TYPE_CHECKING:
    from .qtable import QTableFile

LOST_DISTANCE = 3


class Policy(Protocol):
    """A batched policy: actions for a batch, given what the environments return."""

    def reset(self, obs: NDArray[np.float64], feature_names: Sequence[str]) -> NDArray[np.int64]:
        """First actions, from the first observations (B, F)."""
        ...

    def step(self, obs: NDArray[np.float64], ended: NDArray[np.bool_],
             final_obs: NDArray[np.float64] | None) -> NDArray[np.int64]:
        """Next actions after a tick (``ended`` environments are in a new episode)."""
        ...


def wilson_interval(successes: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion (95 % by default).

    Examples
    --------
    >>> lo, hi = wilson_interval(50, 100)
    >>> round(lo, 4), round(hi, 4)
    (0.4038, 0.5962)
    """
    if n <= 0:
        return (float("nan"), float("nan"))
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    # the interval always holds p; clamp the rounding at p = 0 or 1
    return (min(max(0.0, centre - half), p), max(min(1.0, centre + half), p))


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
        min_hold: int = PAPER.min_hold,
        fallback: str = PAPER.fallback,
        seed: int | None = None,
        action_inputs: ArrayLike | None = None,
        scripted: Callable[[NDArray[np.float64]], NDArray[np.int64]] | None = None,
    ) -> None:
        if fallback not in FALLBACKS:
            raise OptionError("fallback", fallback, FALLBACKS)
        if fallback == "scripted" and scripted is None:
            raise OptionError("fallback", fallback, "scripted without a scripted policy",
                              "the scripted fallback needs a scripted policy")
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
            c = codes[start:start + 256, None, :]
            lost = (c == LOST) != (rows[None] == LOST)
            dist = np.where(lost, LOST_DISTANCE, np.abs(c - rows[None])).sum(axis=2)
            out[start:start + 256] = self._known[np.argmin(dist, axis=1)]
        return out

    def _choose(self, codes: NDArray[np.int32], rank: NDArray[np.int64],
                obs: NDArray[np.float64]) -> NDArray[np.int64]:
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
    def from_file(cls, qf: QTableFile, *, seed: int | None = None,
                  scripted: Callable[[NDArray[np.float64]], NDArray[np.int64]] | None = None,
                  max_hold: int | None = None, fallback: str | None = None) -> GreedyQPolicy:
        """The greedy policy of a Q-table file, with the holds and fallback it was learnt with.

        ``max_hold`` and ``fallback`` override the table's metadata when given.
        """
        meta = qf.metadata
        return cls(qf.table, qf.encoder, max_hold=max_hold or int(meta.get("max_hold", 50)),
                   min_hold=int(meta.get("min_hold", 1)),
                   fallback=fallback or str(meta.get("fallback", "nearest")), seed=seed,
                   scripted=scripted)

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

    def step(self, obs: NDArray[np.float64], ended: NDArray[np.bool_],
             final_obs: NDArray[np.float64] | None) -> NDArray[np.int64]:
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

    def step(self, obs: NDArray[np.float64], ended: NDArray[np.bool_],
             final_obs: NDArray[np.float64] | None) -> NDArray[np.int64]:
        """Actions for the current observations."""
        return np.asarray(self.fn(obs), dtype=np.int64)


@dataclass(frozen=True)
class Evaluation:
    """Outcome of evaluating a policy.

    Attributes
    ----------
    episodes, successes : int
    success_rate : float
    ci_low, ci_high : float
        95 % Wilson interval of the success rate.
    mean_steps : float
        Mean episode length (ticks).
    mean_return : float
        Mean undiscounted return.
    decisions, fallback_decisions : int
        Decisions of a greedy Q policy and how many used the fallback (0 for baselines).
    """

    episodes: int
    successes: int
    success_rate: float
    ci_low: float
    ci_high: float
    mean_steps: float
    mean_return: float
    decisions: int = 0
    fallback_decisions: int = 0


def evaluate_policy(env: VecEnv, policy: Policy, episodes: int) -> Evaluation:
    """Run ``policy`` in ``env`` for exactly ``episodes`` episodes (a quota per environment)."""
    obs, _ = env.reset()
    b = obs.shape[0]
    quota = np.full(b, episodes // b) + (np.arange(b) < episodes % b)
    finished = np.zeros(b, dtype=np.int64)
    a = policy.reset(obs, list(env.feature_names))
    steps = np.zeros(b, dtype=np.int64)
    ret = np.zeros(b)
    success = np.zeros(b, dtype=bool)
    n_succ, total_steps, total_ret, n_ep = 0, 0, 0.0, 0
    while np.any(finished < quota):
        obs, reward, term, trunc, info = env.step(a)
        r = np.asarray(reward, dtype=float)
        steps += 1
        ret += r
        success |= r > 0
        ended = np.asarray(term, dtype=bool) | np.asarray(trunc, dtype=bool)
        count = ended & (finished < quota)
        if count.any():
            n_succ += int(success[count].sum())
            total_steps += int(steps[count].sum())
            total_ret += float(ret[count].sum())
            n_ep += int(count.sum())
        finished += ended
        steps[ended] = 0
        ret[ended] = 0.0
        success[ended] = False
        a = policy.step(obs, ended, info.get("final_obs"))
    lo, hi = wilson_interval(n_succ, n_ep)
    return Evaluation(
        episodes=n_ep, successes=n_succ, success_rate=n_succ / max(n_ep, 1), ci_low=lo,
        ci_high=hi, mean_steps=total_steps / max(n_ep, 1), mean_return=total_ret / max(n_ep, 1),
        decisions=int(getattr(policy, "decisions_", 0)),
        fallback_decisions=int(getattr(policy, "fallbacks_", 0)),
    )


def _baseline(name: str, seed: int | None) -> Policy:
    from .. import sim

    if name == "scripted":
        return FunctionPolicy(sim.scripted_policy)
    rng = np.random.default_rng(seed)
    return FunctionPolicy(lambda obs: sim.random_policy(obs, rng))


def evaluate_named_policy(
    policy: str,
    *,
    task: str | None = None,
    episodes: int = 1000,
    seed: int | None = 0,
    num_envs: int = 100,
    fallback: str | None = None,
    max_hold: int | None = None,
) -> tuple[Evaluation, str]:
    """Evaluate a Q-table file, or the baseline ``scripted`` / ``random``, in the simulator.

    Returns the evaluation and the task used (default: the table's own task).
    """
    from .. import sim

    if policy in ("scripted", "random"):
        if task is None:
            raise OptionError("task", None, ("shoot", "pass"),
                              f"the {policy} baseline needs a task")
        pol: Policy = _baseline(policy, seed)
    else:
        from .qtable import read_qtable

        qf = read_qtable(policy)
        table_task = qf.metadata.get("task")
        task = task or table_task
        if task is None:
            raise OptionError("task", None, ("shoot", "pass"),
                              f"{policy}: the Q-table records no task")
        names = sim.feature_names(task == "pass")
        missing = [c for c in qf.encoder.obs_columns if c not in names]
        if missing:
            raise ModelError(policy, f"the {task!r} task does not observe {missing}")
        pol = GreedyQPolicy.from_file(qf, seed=seed, scripted=sim.scripted_policy,
                                      max_hold=max_hold, fallback=fallback)
    env = sim.VecSoccerEnv(min(num_envs, episodes), task=task, seed=seed)
    return evaluate_policy(env, pol, episodes), task

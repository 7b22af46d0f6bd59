"""Online Q-learning in batched environments (the simulator's ``VecSoccerEnv``).

Every environment of the batch runs the paper's loop (Fig. 2) with action
persistence: the chosen primitive is held until the quantized state changes,
the hold reaches ``max_hold`` ticks, or the episode ends; the finished hold is
one semi-MDP update (Eq. 9 with target ``r^(k) + gamma^k (1 - terminated)
max Q(s', .)``; Bradtke & Duff 1995).  The environment interface is the one
of ``cvatool.sim.VecSoccerEnv``: ``reset() -> (obs, info)``, ``step(actions)
-> (obs, reward, terminated, truncated, info)``, same-step autoreset with
``info["final_obs"]``, and ``feature_names``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import NotFittedError, OptionError
from .config import PAPER
from .macro import MacroBatch, MacroTransitions, n_step
from .offline import OfflineQ
from .qlearning import QLearner, QTable
from .states import StateEncoder
from .stream import StateStream
from .sweeping import PrioritizedSweeping
from .traces import WatkinsTraces

SIM_ACTIONS = np.array([(1, 0), (1, 1), (1, -1), (0, 0), (-1, 0), (-1, 1), (-1, -1)], dtype=float)
"""The simulator's action table (v, phi) by action id (DESIGN.md; ``cvatool.sim.ACTIONS``)."""


class VecEnv(Protocol):
    """The batched environment interface the learner needs."""

    @property
    def feature_names(self) -> Sequence[str]:
        """Contract column names of the observation vector."""
        ...

    def reset(self) -> tuple[NDArray[np.float64], dict[str, Any]]:
        """Start every environment; observations (B, F)."""
        ...

    def step(
        self, actions: NDArray[np.int64]
    ) -> tuple[
        NDArray[np.float64],
        NDArray[np.float64],
        NDArray[np.bool_],
        NDArray[np.bool_],
        dict[str, Any],
    ]:
        """Apply one action per environment; autoreset ended ones."""
        ...


def action_inputs_for(encoder: StateEncoder, table: ArrayLike | None = None) -> NDArray[np.float64]:
    """The input vector of each action id, in the encoder's input order, (n_actions, m).

    The default table is the simulator's (v, phi) table for inputs ``u.v, u.phi``.
    """
    m = len(encoder.input_columns)
    if m == 0:
        return np.zeros((len(SIM_ACTIONS), 0))
    acts = SIM_ACTIONS if table is None else np.asarray(table, dtype=float)
    names = list(encoder.input_columns)
    if table is None and names != ["u.v", "u.phi"]:
        raise OptionError(
            "action_inputs",
            None,
            "given for inputs other than u.v, u.phi",
            f"no action table for inputs {names}; expected u.v, u.phi",
        )
    if acts.shape[1] != m:
        raise OptionError(
            "action_inputs",
            acts.shape,
            f"a table of {m} inputs per action",
            f"action table has {acts.shape[1]} inputs, the models {m}",
        )
    return acts


@dataclass(frozen=True)
class OnlineStats:
    """Summary of an online run.

    Attributes
    ----------
    episodes, env_steps, updates : int
        Finished episodes, environment ticks (summed over the batch), macro updates.
    seconds : float
        Wall time of the run.
    successes : int
        Episodes with a positive reward (a goal, or a pass that hit the partner).
    last_success_rate : float
        Success rate over the last 10 % of the episodes (still exploring).
    history : ndarray of bool
        Per episode, in the order they ended, whether it succeeded (a learning
        curve: :func:`cvatool.rl.curve.success_curve`).
    """

    episodes: int
    env_steps: int
    updates: int
    seconds: float
    successes: int
    last_success_rate: float
    history: NDArray[np.bool_] = field(
        default_factory=lambda: np.zeros(0, dtype=bool), repr=False, compare=False
    )

    @property
    def steps_per_second(self) -> float:
        """Environment ticks per second."""
        return self.env_steps / self.seconds if self.seconds > 0 else float("nan")


class OnlineQLearning:
    """Learn Q online in a batched environment.

    Parameters
    ----------
    encoder : StateEncoder
        The state (``cva``, ``current`` or ``discrete``).
    episodes : int
        Episodes to finish (summed over the batch).
    gamma, alpha, alpha_power, alpha_floor, epsilon_start, epsilon_end, epsilon_decay : see QLearner
    max_hold : int
        Cap on a hold, in ticks (a decision point at the cap).
    min_hold : int
        Ticks before a state change can end a hold (1: the paper's rule).
    n_actions : int
        Number of actions.
    action_inputs : array_like, (n_actions, m), optional
        Input vector of each action (the simulator's (v, phi) table by default).
    seed : int or None
        Seed of the exploration generator.
    refit : bool
        After learning, replace Q by the offline fixed point (:class:`~.offline.OfflineQ`)
        of every macro transition experienced: Eq. (9) with 1/visits averaging run to
        convergence on the data, free of the learning-rate noise (certainty
        equivalence; Bradtke & Duff 1995).  Default False.
    refit_tol : float
        Tolerance of that fixed point.
    n_step : int
        The refit's targets are n-step returns of the holds taken
        (:func:`~.macro.n_step`; 1: one-step).
    prior_visits : float
        The refit's pseudo-visits of value 0 per state-action (:class:`~.offline.OfflineQ`).
    trace_lambda : float
        Eligibility traces: Watkins's Q(lambda) over holds (:mod:`~.traces`);
        0 (default): the one-step update.
    plan_every : int
        Every this many episodes, replace Q by the refit's fixed point of the
        experience so far, so that the behaviour acts on planned values while
        it learns (model-based planning run to convergence: the limit that
        prioritised sweeping, Moore & Atkeson 1993, approaches with fewer
        backups); 0 (default): never.
    sweep_budget : int
        Prioritized sweeping (:mod:`~.sweeping`): after every tick's holds, up
        to this many model backups, the most urgent first; 0 (default): none.

    Attributes
    ----------
    learner_ : QLearner
    table_ : QTable
    stats_ : OnlineStats
    """

    def __init__(
        self,
        encoder: StateEncoder,
        *,
        episodes: int = 10_000,
        gamma: float = PAPER.gamma,
        alpha: float | None = PAPER.alpha,
        alpha_power: float = PAPER.alpha_power,
        alpha_floor: float = PAPER.alpha_floor,
        epsilon_start: float = PAPER.epsilon_start,
        epsilon_end: float = PAPER.epsilon_end,
        epsilon_decay: float = PAPER.epsilon_decay,
        max_hold: int = PAPER.max_hold,
        min_hold: int = PAPER.min_hold_for(None),
        n_actions: int = PAPER.n_actions,
        action_inputs: ArrayLike | None = None,
        seed: int | None = None,
        refit: bool = PAPER.refit,
        refit_tol: float = PAPER.refit_tol,
        n_step: int = PAPER.n_step,
        prior_visits: float = PAPER.prior_visits,
        trace_lambda: float = PAPER.trace_lambda,
        plan_every: int = PAPER.plan_every,
        sweep_budget: int = PAPER.sweep_budget,
    ) -> None:
        self.encoder = encoder
        self.episodes = episodes
        self.gamma = gamma
        self.alpha = alpha
        self.alpha_power = alpha_power
        self.alpha_floor = alpha_floor
        self.epsilon_start = epsilon_start
        self.epsilon_end = epsilon_end
        self.epsilon_decay = epsilon_decay
        self.max_hold = max_hold
        self.min_hold = min_hold
        self.n_actions = n_actions
        self.action_inputs = action_inputs
        self.seed = seed
        self.refit = refit
        self.refit_tol = refit_tol
        self.n_step = n_step
        self.prior_visits = prior_visits
        self.trace_lambda = trace_lambda
        self.plan_every = plan_every
        self.sweep_budget = sweep_budget

    def fit(
        self, env: VecEnv, progress: Callable[[int, int], None] | None = None
    ) -> OnlineQLearning:
        """Run until ``episodes`` episodes have ended; ``progress(done, total)`` after each tick."""
        rng = np.random.default_rng(self.seed)
        learner = QLearner(
            self.n_actions,
            gamma=self.gamma,
            alpha=self.alpha,
            alpha_power=self.alpha_power,
            alpha_floor=self.alpha_floor,
            epsilon_start=self.epsilon_start,
            epsilon_end=self.epsilon_end,
            epsilon_decay=self.epsilon_decay,
        ).start(len(self.encoder.state_columns))
        table = learner.table_
        inputs = action_inputs_for(self.encoder, self.action_inputs)
        obs, _ = env.reset()
        b = obs.shape[0]
        stream = StateStream(self.encoder, list(env.feature_names), b)
        s = table.state_ids(stream.reset(obs))
        macro = MacroBatch(b, self.gamma, self.max_hold, self.min_hold)
        traces = WatkinsTraces(b, self.trace_lambda) if self.trace_lambda > 0 else None
        sweeper = PrioritizedSweeping(self.sweep_budget) if self.sweep_budget else None
        keep = self.refit or self.plan_every > 0
        planned = 0
        a = learner.act(s, rng, learner.epsilon(0.0))
        macro.begin(np.ones(b, dtype=bool), s, a)
        done, steps, successes = 0, 0, 0
        ep_success = np.zeros(b, dtype=bool)
        history: list[bool] = []
        seen: list[MacroTransitions] = []
        # the order of each environment's holds, for n-step targets in the refit
        last_of = np.full(b, -1, dtype=np.int64)
        links = np.full(1024, -1, dtype=np.int64)
        count = 0
        t0 = time.perf_counter()
        while done < self.episodes:
            obs, reward, term, trunc, info = env.step(a)
            r = np.asarray(reward, dtype=float)
            term = np.asarray(term, dtype=bool)
            ended = term | np.asarray(trunc, dtype=bool)
            codes, final_codes = stream.step(inputs[a], obs, ended, info.get("final_obs"))
            s_now = table.state_ids(codes)
            s_end = s_now.copy()
            if ended.any():
                s_end[ended] = table.state_ids(final_codes[ended])
            macro.accumulate(r)
            dec = macro.decisions(s_end, ended)
            if dec.any():
                tr = macro.transitions(dec, s_end, term)
                envs = np.flatnonzero(dec)
                if keep:
                    seen.append(tr)
                    new = count + np.arange(envs.size)
                    count += envs.size
                    if count > links.size:
                        links = np.concatenate(
                            [links, np.full(max(count, links.size), -1, dtype=np.int64)]
                        )
                    prev = last_of[envs]
                    links[prev[prev >= 0]] = new[prev >= 0]
                    last_of[envs] = np.where(ended[envs], -1, new)
                if traces is None:
                    learner.update(
                        tr.state, tr.action, tr.reward, tr.discount, tr.next_state, tr.terminated
                    )
                else:
                    traces.update(learner, envs, tr)
                if sweeper is not None:
                    sweeper.observe(table, tr)
                    sweeper.sweep(table)
                eps = learner.epsilon(done / max(self.episodes, 1))
                a = a.copy()
                a[dec] = learner.act(s_now[dec], rng, eps)
                macro.begin(dec, s_now, a)
                if traces is not None:
                    # Watkins: an exploratory action, or a new episode, ends the traces
                    greedy = table.q[s_now[envs], a[envs]] >= table.max_q(s_now[envs])
                    traces.cut(envs[~greedy | ended[envs]])
            ep_success |= r > 0
            steps += b
            if ended.any():
                n_end = int(ended.sum())
                done += n_end
                successes += int(ep_success[ended].sum())
                history.extend(ep_success[ended].tolist())
                ep_success[ended] = False
                if (
                    self.plan_every > 0
                    and done // self.plan_every > planned
                    and done < self.episodes
                ):
                    planned = done // self.plan_every
                    self._refit(table, seen, links[:count])
            if progress is not None:
                progress(min(done, self.episodes), self.episodes)
        if self.refit and seen:
            self._refit(table, seen, links[:count])
        tail = history[-max(1, len(history) // 10) :]
        self.learner_ = learner
        self.table_ = table
        self.stats_ = OnlineStats(
            episodes=done,
            env_steps=steps,
            updates=learner.updates_,
            seconds=time.perf_counter() - t0,
            successes=successes,
            last_success_rate=float(np.mean(tail)) if tail else float("nan"),
            history=np.asarray(history, dtype=bool),
        )
        return self

    def _refit(self, table: QTable, seen: list[MacroTransitions], links: NDArray[np.int64]) -> None:
        def cat(name: str) -> Any:
            return np.concatenate([getattr(p, name) for p in seen])

        tr = MacroTransitions(
            cat("state"),
            cat("action"),
            cat("reward"),
            cat("discount"),
            cat("next_state"),
            cat("terminated"),
            cat("ticks"),
            following=links,
        )
        self.transitions_ = tr
        tr = n_step(tr, self.n_step)
        off = OfflineQ(self.n_actions, tol=self.refit_tol, prior_visits=self.prior_visits).fit(
            tr, table.n_states
        )
        n = table.n_states
        table.q[:n] = off.q_[:n]
        self.refit_ = off

    def check_fitted(self) -> QTable:
        """The learned table; ``NotFittedError`` before :meth:`fit`."""
        if not hasattr(self, "table_"):
            raise NotFittedError("OnlineQLearning is not fitted: call fit() first")
        return self.table_

"""Every setting of the learner, in one frozen, validated dataclass: the library owns its defaults.

:class:`LearnConfig` holds the state (kind, agents, bins, which frames and
inputs the CVA window uses), the learning rule (gamma, the decaying rate,
exploration, the holds, the final refit) and the greedy policy's fallback.
Its defaults are the configuration that learned in our simulator (README,
"learn"; ``docs/learning-experiments.md``); :meth:`LearnConfig.paper` is the
literal reading of the paper, which did not learn here.  ``cvatool learn``
only maps its flags onto these fields, and the Table 4 reproduction runs both.

This module imports nothing heavy, so the command line can show the defaults
in ``--help`` without importing numpy.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, replace
from typing import Any

from ..errors import OptionError

__all__ = [
    "DEFAULT_MIN_HOLD",
    "FALLBACKS",
    "INTERRUPTED",
    "PAPER",
    "PAPER_BINS",
    "STATE_KINDS",
    "LearnConfig",
]

PAPER_BINS: tuple[float, ...] = (-2.0, -1.0, 1.0, 2.0)
"""The paper's bin edges for a unit-variance element (5 cells)."""

DEFAULT_MIN_HOLD = 5
"""The ``min_hold`` of a task without an entry in ``LearnConfig.default_min_hold``."""

STATE_KINDS = ("cva", "current", "discrete")
"""The state kinds: the CVA state, the current position, labels already in the log."""

FALLBACKS = ("nearest", "random", "scripted")
"""What the greedy policy does in a state without any seen action."""

INTERRUPTED = ("keep", "drop")
"""Offline: what becomes of a logged hold its behaviour interrupted (``interrupted``)."""


@dataclass(frozen=True)
class LearnConfig:
    """The learner's settings; the default is the tuned configuration.

    Attributes
    ----------
    state : {"cva", "current", "discrete"}
        The state kind (``discrete``: offline only).
    agents : tuple of str or None
        The subset of the task's agents in the state (None: the task's entry of
        ``default_agents``, else all of them).
    default_agents : tuple of (str, tuple of str)
        Per task, the agents of the state when ``agents`` is None (a mapping
        is accepted); a task without an entry uses all its agents.
    bins : tuple of float
        Cell edges of every (standardized) state element; the paper's -2, -1, 1, 2.
    use_current_frame : bool
        cva: mu(t+1) with u(t) at its mean (the newest frame) instead of the
        paper's mu(t) from frames up to t - 1.
    inputs_at_mean : bool
        cva: the window's inputs at their means, so the action just taken
        cannot change the state by itself.
    remember_lost : bool
        A lost agent keeps the cells where it was last seen.
    dims : tuple of (str, int)
        cva: keep the first k states of an agent (a mapping is accepted; default
        the first 2 of the ball and the first 3 of the pass partner ``agent``,
        the best of docs/learning-experiments.md, round 4); with
        ``agents`` None or these default dims, entries of agents not in the
        state are ignored.
    episodes : int
        Online: episodes to learn.
    num_envs : int
        Online: simulated environments in the batch.
    gamma : float
        Discount per tick, in (0, 1].
    max_hold : int
        Cap on a held action (a decision at the cap).
    min_hold : int or None
        Online: the ticks before a state change can end a hold (1: the
        paper's rule); None: the task's entry of ``default_min_hold``
        (:meth:`min_hold_for`).
    default_min_hold : tuple of (str, int)
        Per task, the ``min_hold`` when it is None (a mapping is accepted; a
        task without an entry: 5; cut to ``max_hold``): shooting 5, passing 1
        (the paper's rule), the best of docs/learning-experiments.md, round 4.
    alpha : float or None
        A constant learning rate, or None for ``visits^-alpha_power`` floored
        at ``alpha_floor``.
    alpha_power, alpha_floor : float
    epsilon_start, epsilon_end, epsilon_decay : float
        Epsilon-greedy exploration, falling linearly from start to end over the
        first ``epsilon_decay`` of the episodes.
    refit : bool
        Online: end with the offline fixed point of every transition experienced.
    refit_tol, tol : float
        Tolerance of that refit, and of offline learning's sweeps.
    n_step : int
        The targets of the refit and of offline learning are n-step returns
        of the holds taken (:func:`cvatool.rl.macro.n_step`; 1: Eq. 9's one step).
    trace_lambda : float
        Online: eligibility traces, Watkins's Q(lambda) over the holds
        (:mod:`cvatool.rl.traces`), lambda in [0, 1]; 0: the one-step update.
    plan_every : int
        Online: every this many episodes, Q becomes the refit's fixed point of
        the experience so far, so the behaviour acts on planned values (0:
        never).  Default 1000: passing 64.5 % against 58.5 % without (4 seeds,
        docs/learning-experiments.md, round 6), shooting unchanged.
    sweep_budget : int
        Online: prioritized sweeping (Moore & Atkeson 1993), up to this many
        backups on the experience's model after every tick's holds
        (:mod:`cvatool.rl.sweeping`; 0: off, the default).
    prior_visits : float
        The refit and offline learning average each state-action's targets with
        this many pseudo-targets of 0 (:class:`cvatool.rl.offline.OfflineQ`; 0: none).
    support : float or None
        Offline learning only (not the online refit): the support threshold
        ``tau`` in [0, 1] of discrete BCQ (Fujimoto et al. 2019): an action
        enters ``V``'s max and the greedy policy only where it was taken at
        least ``tau`` times as often as the state's most taken action
        (:class:`cvatool.rl.offline.OfflineQ`; 0: every seen action).  None:
        the task's default (:meth:`support_for`).
    min_count : int
        Offline learning only: an action enters ``V``'s max and the greedy
        policy only where it was taken at least this many times, or is the
        state's most taken one (the count rule of SPIBB, Laroche, Trichelair &
        Tachet des Combes 2019; 0: off).  Both it and ``support`` must hold.
    pessimism : float
        Offline learning only: every backup of a state-action subtracts
        ``pessimism / sqrt(n(s, a))`` (the penalty of pessimistic value
        iteration, Jin, Yang & Wang 2021, with its log factor in the constant;
        0: off).  Neither is the default: docs/learning-experiments.md, round 7.
    default_support : tuple of (str, float)
        Per task, the ``support`` when it is None (a mapping is accepted; a
        task without an entry: 0): shooting 0.5, passing 0.1, the best of
        docs/learning-experiments.md, round 5.
    interrupted : {"keep", "drop"}
        Offline learning: the logged holds are cut at the decision points of
        the greedy policy (``min_hold_for(task)``); a hold the logged
        behaviour interrupted before one is kept (ending in its own state) or
        dropped (:func:`cvatool.rl.macro.macro_transitions`).
    fallback : {"nearest", "random", "scripted"}
        The greedy action in a state never seen in learning.
    n_actions : int
        Number of actions (the simulator's 7).
    """

    state: str = "cva"
    agents: tuple[str, ...] | None = None
    default_agents: tuple[tuple[str, tuple[str, ...]], ...] = (
        ("shoot", ("ball",)),
        ("pass", ("ball", "agent")),
    )
    bins: tuple[float, ...] = PAPER_BINS
    use_current_frame: bool = True
    inputs_at_mean: bool = True
    remember_lost: bool = False
    dims: tuple[tuple[str, int], ...] = (("ball", 2), ("agent", 3))
    episodes: int = 20_000
    num_envs: int = 128
    gamma: float = 0.99
    max_hold: int = 50
    min_hold: int | None = None
    default_min_hold: tuple[tuple[str, int], ...] = (("shoot", 5), ("pass", 1))
    alpha: float | None = None
    alpha_power: float = 0.8
    alpha_floor: float = 0.01
    epsilon_start: float = 1.0
    epsilon_end: float = 0.05
    epsilon_decay: float = 0.8
    refit: bool = True
    refit_tol: float = 1e-7
    n_step: int = 1
    trace_lambda: float = 0.0
    plan_every: int = 1000
    sweep_budget: int = 0
    prior_visits: float = 0.0
    support: float | None = None
    min_count: int = 0
    pessimism: float = 0.0
    default_support: tuple[tuple[str, float], ...] = (("shoot", 0.5), ("pass", 0.1))
    interrupted: str = "keep"
    tol: float = 1e-6
    fallback: str = "nearest"
    n_actions: int = 7

    @classmethod
    def paper(cls, **changes: Any) -> LearnConfig:
        """The paper's literal reading (``changes`` override fields).

        The CVA state mu(t) from frames up to t - 1 with the inputs in the
        window, every state change ends a hold, and Q is what the online
        updates left (no refit).  The rest as the default (the paper gives
        no gamma beyond "slightly less than 1", nor rates or a hold cap).
        """
        base = cls(
            use_current_frame=False,
            inputs_at_mean=False,
            min_hold=1,
            refit=False,
            default_agents=(),
            dims=(),
            bins=PAPER_BINS,
            n_step=1,
            trace_lambda=0.0,
            plan_every=0,
            sweep_budget=0,
            prior_visits=0.0,
            support=0.0,
            min_count=0,
            pessimism=0.0,
            default_support=(),
        )
        return replace(base, **changes)

    def __post_init__(self) -> None:
        """Normalize the containers and check every value (``OptionError`` on a bad one)."""
        object.__setattr__(self, "dims", tuple((str(a), int(k)) for a, k in _pairs(self.dims)))
        object.__setattr__(
            self,
            "default_agents",
            tuple((str(t), tuple(str(a) for a in ags)) for t, ags in _pairs(self.default_agents)),
        )
        for name in ("default_min_hold", "default_support"):
            object.__setattr__(
                self, name, tuple((str(t), v) for t, v in _pairs(getattr(self, name)))
            )
        object.__setattr__(self, "bins", tuple(float(b) for b in self.bins))
        if self.agents is not None:
            object.__setattr__(self, "agents", tuple(str(a) for a in self.agents))
        _choice("state", self.state, STATE_KINDS)
        _choice("fallback", self.fallback, FALLBACKS)
        _choice("interrupted", self.interrupted, INTERRUPTED)
        if not self.bins or any(b <= a for a, b in zip(self.bins, self.bins[1:], strict=False)):
            raise OptionError("bins", list(self.bins), "a non-empty increasing sequence of edges")
        for a, k in self.dims:
            if k < 1:
                raise OptionError("dims", f"{a}={k}", "AGENT=K with K >= 1")
        for name in ("episodes", "num_envs", "max_hold", "n_actions", "n_step"):
            _int_at_least(name, getattr(self, name))
        if self.min_hold is not None:
            _int_at_least("min_hold", self.min_hold)
            if self.min_hold > self.max_hold:
                raise OptionError("min_hold", self.min_hold, f"at most max_hold ({self.max_hold})")
        for _task, k in self.default_min_hold:
            _int_at_least("default_min_hold", k)
        _within("gamma", self.gamma, 0.0, 1.0, low_open=True)
        if self.alpha is not None:
            _within("alpha", self.alpha, 0.0, 1.0, low_open=True)
        _within("alpha_power", self.alpha_power, 0.0, math.inf, low_open=True)
        _within("alpha_floor", self.alpha_floor, 0.0, 1.0)
        _within("epsilon_start", self.epsilon_start, 0.0, 1.0)
        _within("epsilon_end", self.epsilon_end, 0.0, 1.0)
        _within("epsilon_decay", self.epsilon_decay, 0.0, math.inf)
        _within("refit_tol", self.refit_tol, 0.0, math.inf, low_open=True)
        _within("tol", self.tol, 0.0, math.inf, low_open=True)
        _within("prior_visits", self.prior_visits, 0.0, math.inf)
        _within("trace_lambda", self.trace_lambda, 0.0, 1.0)
        _int_at_least("plan_every", self.plan_every, low=0, expected="an integer >= 0 (0: never)")
        _int_at_least("sweep_budget", self.sweep_budget, low=0, expected="an integer >= 0 (0: off)")
        if self.support is not None:
            _within("support", self.support, 0.0, 1.0)
        _int_at_least("min_count", self.min_count, low=0, expected="an integer >= 0 (0: off)")
        _within("pessimism", self.pessimism, 0.0, math.inf)
        if math.isinf(self.pessimism):
            raise OptionError("pessimism", self.pessimism, "a finite number >= 0")
        for _task, v in self.default_support:
            _within("default_support", v, 0.0, 1.0)

    def agents_for(self, task: str) -> tuple[str, ...] | None:
        """The agents of ``task``'s state: ``agents``, else its default (None: all of them)."""
        if self.agents is not None:
            return self.agents
        return dict(self.default_agents).get(task)

    def min_hold_for(self, task: str | None) -> int:
        """The ``min_hold`` of ``task``: ``min_hold``, else its default (5 without an entry).

        A default above ``max_hold`` is cut to it (an explicit ``min_hold`` above it is an error).
        """
        if self.min_hold is not None:
            return self.min_hold
        return min(dict(self.default_min_hold).get(task or "", DEFAULT_MIN_HOLD), self.max_hold)

    def support_for(self, task: str | None) -> float:
        """The offline ``support`` of ``task``: ``support``, else its default (0 if none)."""
        if self.support is not None:
            return float(self.support)
        return float(dict(self.default_support).get(task or "", 0.0))

    @property
    def dims_map(self) -> dict[str, int]:
        """``dims`` as a mapping agent -> states kept."""
        return dict(self.dims)

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe form (``dims`` as a mapping)."""
        d = asdict(self)
        d["dims"] = self.dims_map
        d["bins"] = list(self.bins)
        d["agents"] = None if self.agents is None else list(self.agents)
        d["default_agents"] = {t: list(a) for t, a in self.default_agents}
        d["default_min_hold"] = dict(self.default_min_hold)
        d["default_support"] = dict(self.default_support)
        return d


def _pairs(value: Any) -> Any:
    """The ``(key, value)`` pairs of a mapping, or the pairs given as such."""
    return value.items() if isinstance(value, Mapping) else value


def _choice(name: str, value: Any, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise OptionError(name, value, allowed)


def _int_at_least(name: str, value: Any, *, low: int = 1, expected: str = "") -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise OptionError(name, value, expected or f"an integer >= {low}")


def _within(name: str, value: Any, low: float, high: float, *, low_open: bool = False) -> None:
    ok = (
        isinstance(value, int | float)
        and not isinstance(value, bool)
        and ((low < value if low_open else low <= value) and value <= high)
    )
    if not ok:
        left = "(" if low_open else "["
        raise OptionError(name, value, f"a number in {left}{low:g}, {high:g}]")


PAPER = LearnConfig.paper()
"""The paper's reading: the defaults of the engine classes (``OnlineQLearning``,
``QLearner``, ``MacroBatch``, ``GreedyQPolicy``, ``OfflineQ``), the plain algorithm."""

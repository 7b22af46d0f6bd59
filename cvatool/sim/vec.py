"""The batched soccer environment: B worlds stepped together in numpy.

:class:`VecSoccerEnv` is the core that learning uses; :class:`~cvatool.sim.env.SoccerEnv`
is a batch of one without autoreset.  One step, in order: the opponent chooses
its action, both robots move (collisions cancel the move), the ball rolls
(``explore``: maybe a random roll first), kicks, walls and the goal, the
task's reward and termination, then every camera frame.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import OptionError
from . import tasks
from .agents import Opponent, PolicyFactory, check_strategy
from .camera import CameraGeometry, feature_names, observe
from .settings import Settings
from .world import World, check_actions

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]


class ActionSpace:
    """A ``Discrete(7)``-like action space (no gymnasium needed).

    Parameters
    ----------
    n : int
        Number of actions.
    """

    def __init__(self, n: int = 7) -> None:
        self.n = n
        self.shape: tuple[int, ...] = ()
        self.dtype = np.dtype(np.int64)

    def sample(self, rng: np.random.Generator | None = None) -> int:
        """A uniformly random action id."""
        g = rng if rng is not None else np.random.default_rng()
        return int(g.integers(self.n))

    def contains(self, x: object) -> bool:
        """Whether ``x`` is an action id."""
        return isinstance(x, int | np.integer) and 0 <= int(x) < self.n

    def __repr__(self) -> str:
        return f"Discrete({self.n})"


class _Batch:
    """World + opponent + task over B environments, without autoreset."""

    def __init__(
        self,
        n: int,
        task: str,
        opponent: str | None,
        settings: Settings | None,
        max_steps: int | None,
        rng: np.random.Generator,
        opponent_policy: PolicyFactory | None = None,
    ) -> None:
        self.settings = settings if settings is not None else Settings()
        self.settings.validate()
        self.task = tasks.check_task(task)
        self.opponent_name = check_strategy(
            opponent if opponent is not None else tasks.DEFAULT_OPPONENT[task]
        )
        self.n = n
        self.rng = rng
        self.has_opponent = self.opponent_name != "none"
        self.world = World(
            n,
            2 if self.has_opponent else 1,
            self.settings,
            self.settings.learner_robot(self.task),
            rng,
        )
        self.geom = CameraGeometry.from_settings(self.settings)
        o = self.settings.opponent
        self.opponent = (
            Opponent(
                self.opponent_name,
                n,
                self.world,
                rng,
                (o.random_hold_min, o.random_hold_max),
                o.chaser_deadband_deg,
                opponent_policy,
            )
            if self.has_opponent
            else None
        )
        self.max_steps = (
            max_steps if max_steps is not None else tasks.max_steps(task, self.settings)
        )
        self.feature_names = feature_names(self.has_opponent)
        self.t = np.zeros(n, dtype=np.int64)
        self.last_touch = np.full(n, -1, dtype=np.int64)
        self._all = np.arange(n)

    def reset_envs(self, idx: IntArray) -> None:
        tasks.reset(self.task, self.world, idx, self.rng)
        self.t[idx] = 0
        self.last_touch[idx] = -1
        if self.opponent is not None:
            self.opponent.reset(idx)

    def observe(self, idx: IntArray | None = None) -> FloatArray:
        """The learner's camera features, for all environments or ``idx``."""
        w = self.world
        sel = self._all if idx is None else idx
        other = None
        if self.has_opponent:
            other = (w.rx[sel, 1], w.ry[sel, 1], w.rc[sel, 1], w.rs[sel, 1])
        return observe(
            self.geom,
            self.rng,
            (w.rx[sel, 0], w.ry[sel, 0], w.rc[sel, 0], w.rs[sel, 0]),
            (w.bx[sel], w.by[sel]),
            other,
            self.has_opponent,
        )

    def opponent_view(self) -> FloatArray:
        """The opponent's own camera features (ball, goal, line), occluded by the learner."""
        w = self.world
        return observe(
            self.geom,
            self.rng,
            (w.rx[:, 1], w.ry[:, 1], w.rc[:, 1], w.rs[:, 1]),
            (w.bx, w.by),
            (w.rx[:, 0], w.ry[:, 0], w.rc[:, 0], w.rs[:, 0]),
            False,
        )

    def step(self, actions: IntArray) -> tuple[FloatArray, BoolArray, BoolArray, dict[str, Any]]:
        w = self.world
        if self.opponent is not None:
            own = self.opponent_view() if self.opponent.needs_camera else None
            acts = np.stack([actions, self.opponent.act(own)], axis=1)
        else:
            acts = actions[:, None]
        collision = w.move_robots(acts)
        if self.task == "explore":
            tasks.random_rolls(w, self.rng)
        w.roll_ball()
        touched = w.kick()
        goal = w.walls()
        if self.has_opponent:
            hit = touched[:, 1] & (self.last_touch == 0)
            self.last_touch = np.where(
                touched[:, 0], 0, np.where(touched[:, 1], 1, self.last_touch)
            )
        else:
            hit = np.zeros(self.n, dtype=bool)
            self.last_touch = np.where(touched[:, 0], 0, self.last_touch)
        reward, terminated = tasks.rewards(self.task, self.settings, goal, hit, collision)
        if self.task != "shoot" and goal.any():
            tasks.place_ball(w, np.nonzero(goal)[0], self.rng)
        self.t += 1
        truncated = (self.t >= self.max_steps) & ~terminated
        info = {"collision": collision, "goal": goal, "hit": hit, "touched": touched[:, 0].copy()}
        return reward, terminated, truncated, info


class VecSoccerEnv:
    """B soccer worlds stepped together in numpy, with same-step autoreset.

    Parameters
    ----------
    num_envs : int
        Batch size B.
    task : {"explore", "shoot", "pass"}
    opponent : str, optional
        ``none``, ``stationary``, ``random``, ``forward-left``, ``forward-right``,
        ``chaser`` or ``policy:PATH``; default by task (explore: random, shoot:
        none, pass: chaser).
    settings : Settings, optional
    seed : int, optional
        Seeds the batch's ``numpy.random.Generator`` (all randomness).
    max_steps : int, optional
        Truncation length; default the task's (``explore.max_steps``,
        ``shoot.max_steps``, ``passing.max_steps``).
    opponent_policy : PolicyFactory, optional
        What makes the ``policy:PATH`` opponent's policy (for example
        ``cvatool.rl.greedy_policy_factory(PATH)``); without it the file is
        read in the minimal form of :func:`cvatool.sim.load_policy`.

    Attributes
    ----------
    feature_names : list of str
        Contract columns of the observation vector (``y.ball.xc``, ...).
    action_space : ActionSpace
        Discrete(7) of a single environment.

    Notes
    -----
    ``step`` resets an ended environment (terminated or truncated) in the same
    call: its returned observation is the new episode's first, and
    ``info["final_obs"]`` holds the ended episode's last observation (rows of
    environments that did not end equal ``obs``).

    Examples
    --------
    >>> env = VecSoccerEnv(4, task="shoot", seed=0)
    >>> obs, info = env.reset()
    >>> obs.shape
    (4, 12)
    >>> obs, reward, terminated, truncated, info = env.step(np.zeros(4, dtype=int))
    """

    def __init__(
        self,
        num_envs: int,
        *,
        task: str = "explore",
        opponent: str | None = None,
        settings: Settings | None = None,
        seed: int | None = None,
        max_steps: int | None = None,
        opponent_policy: PolicyFactory | None = None,
    ) -> None:
        if num_envs < 1:
            raise OptionError("num_envs", num_envs, "an integer >= 1")
        self.num_envs = num_envs
        self._seed = seed
        self._core = _Batch(
            num_envs,
            task,
            opponent,
            settings,
            max_steps,
            np.random.default_rng(seed),
            opponent_policy,
        )
        self.feature_names = self._core.feature_names
        self.action_space = ActionSpace(7)
        self.settings = self._core.settings
        self.task = self._core.task
        self.opponent = self._core.opponent_name
        self.max_steps = self._core.max_steps

    @property
    def world(self) -> World:
        """The batched world state (read it; change it only in tests)."""
        return self._core.world

    @property
    def episode_step(self) -> IntArray:
        """Steps taken in each environment's current episode."""
        return self._core.t

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[FloatArray, dict[str, Any]]:
        """Reset every environment.

        Parameters
        ----------
        seed : int, optional
            Re-seed the generator first.
        options : dict, optional
            Unused (Gymnasium's signature).

        Returns
        -------
        obs : ndarray, shape (B, F)
        info : dict
        """
        if seed is not None:
            self._core.rng = np.random.default_rng(seed)
            self._core.world.rng = self._core.rng
            if self._core.opponent is not None:
                self._core.opponent.held.rng = self._core.rng
        self._core.reset_envs(self._core._all)
        return self._core.observe(), {}

    def step(
        self, actions: object
    ) -> tuple[FloatArray, FloatArray, BoolArray, BoolArray, dict[str, Any]]:
        """Advance every environment one step (dt), resetting the ended ones.

        Parameters
        ----------
        actions : array_like of int, shape (B,)
            Action ids 0..6 (rows of :data:`~cvatool.sim.ACTIONS`).

        Returns
        -------
        obs : ndarray, shape (B, F)
        reward : ndarray, shape (B,)
        terminated, truncated : ndarray of bool, shape (B,)
        info : dict
            ``final_obs`` (B, F); ``collision``, ``goal``, ``hit``, ``touched``
            (B,) bool flags of this step.

        Raises
        ------
        InvalidActionError
            On a wrong shape or an id outside 0..6.
        """
        a = check_actions(actions, self.num_envs)
        reward, terminated, truncated, info = self._core.step(a)
        obs = self._core.observe()
        ended = terminated | truncated
        info["final_obs"] = obs.copy()
        if ended.any():
            idx = np.nonzero(ended)[0]
            self._core.reset_envs(idx)
            obs[idx] = self._core.observe(idx)
        return obs, reward, terminated, truncated, info

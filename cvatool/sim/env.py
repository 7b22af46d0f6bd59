"""One soccer environment with Gymnasium's shape (a batch of one, no autoreset).

Resets use the batched code; steps use the scalar twin of :mod:`cvatool.sim._single`
(the same physics and random draws on Python floats), because numpy's
per-call cost dominates a batch of one.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import tasks
from ._single import ScalarWorld
from .agents import FORWARD, LEFT, RIGHT
from .render import Snapshot
from .settings import InvalidActionError, Settings
from .vec import ActionSpace, _Batch
from .world import STOP, World, action_id

FloatArray = NDArray[np.float64]


class SoccerEnv:
    """The soccer world for one learner, with Gymnasium's ``reset``/``step``.

    Parameters
    ----------
    task : {"explore", "shoot", "pass"}
    opponent : str, optional
        As :class:`~cvatool.sim.VecSoccerEnv`; default by task.
    settings : Settings, optional
    max_steps : int, optional
        Truncation length; default the task's.

    Attributes
    ----------
    feature_names : list of str
        Contract columns of the observation (``y.ball.xc``, ...).
    action_space : ActionSpace
        Discrete(7); action ids index :data:`~cvatool.sim.ACTIONS`.

    Examples
    --------
    >>> env = SoccerEnv(task="explore", opponent="stationary")
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape
    (16,)
    >>> obs, reward, terminated, truncated, info = env.step(0)
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(
        self,
        task: str = "explore",
        opponent: str | None = None,
        settings: Settings | None = None,
        max_steps: int | None = None,
    ) -> None:
        self._core = _Batch(1, task, opponent, settings, max_steps, np.random.default_rng())
        self.feature_names = self._core.feature_names
        self.action_space = ActionSpace(7)
        self.settings = self._core.settings
        self.task = self._core.task
        self.opponent = self._core.opponent_name
        self.max_steps = self._core.max_steps
        self._needs_reset = True
        self._idx = np.zeros(1, dtype=np.int64)
        self._fast = ScalarWorld(self._core.world, self._core.geom)
        self._dirty = False
        self._t = 0
        self._last_touch = -1
        self._opp_left = 0
        self._opp_action = STOP
        opp = self.opponent
        self._fixed = {"stationary": STOP, "forward-left": LEFT, "forward-right": RIGHT}.get(opp)
        self._deadband = np.radians(self.settings.opponent.chaser_deadband_deg)

    @property
    def world(self) -> World:
        """The world state (a batch of one; changes made to it are used by the next step)."""
        self._fast.store()
        self._dirty = True
        return self._core.world

    def snapshot(self) -> Snapshot:
        """Where the robots and the ball are now, for :mod:`cvatool.sim.render`."""
        if self._dirty:
            return Snapshot.from_world(self._core.world)
        f = self._fast
        agent = (f.rx[1], f.ry[1], f.th[1]) if f.nr == 2 else None
        return Snapshot((f.rx[0], f.ry[0], f.th[0]), (f.bx, f.by), agent)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[FloatArray, dict[str, Any]]:
        """Start an episode.

        Parameters
        ----------
        seed : int, optional
            Seed the environment's generator (all randomness); without it the
            generator goes on (fresh entropy on the first reset).
        options : dict, optional
            Unused.

        Returns
        -------
        obs : ndarray, shape (F,)
        info : dict
        """
        if seed is not None:
            self._core.rng = np.random.default_rng(seed)
            self._core.world.rng = self._core.rng
            if self._core.opponent is not None:
                self._core.opponent.held.rng = self._core.rng
        self._core.reset_envs(self._idx)
        self._fast.load()
        self._dirty = False
        self._t = 0
        self._last_touch = -1
        self._opp_left = 0
        self._opp_action = STOP
        self._needs_reset = False
        return self._core.observe()[0], {}

    def step(
        self, action: int | tuple[int, int]
    ) -> tuple[FloatArray, float, bool, bool, dict[str, Any]]:
        """Advance one step (dt).

        Parameters
        ----------
        action : int or (v, phi)
            An action id 0..6, or a command ``(v, phi)``.

        Returns
        -------
        obs : ndarray, shape (F,)
        reward : float
        terminated, truncated : bool
        info : dict
            ``collision``, ``goal``, ``hit``, ``touched`` flags of this step.

        Raises
        ------
        InvalidActionError
            For an unknown id or a command ``(0, +-1)``.
        RuntimeError
            When called before :meth:`reset` or after the episode ended.
        """
        if self._needs_reset:
            raise RuntimeError("call reset() before step(), and again after an episode ends")
        if isinstance(action, tuple | list):
            if len(action) != 2:
                raise InvalidActionError(f"a command is (v, phi), got {action!r}")
            a = action_id(int(action[0]), int(action[1]))
        elif isinstance(action, int | np.integer) and 0 <= int(action) < 7:
            a = int(action)
        else:
            raise InvalidActionError(f"action {action!r} is not an id 0..6 nor a (v, phi) pair")
        return self._step(a)

    def _opponent_action(self) -> int:
        if self._fixed is not None:
            return self._fixed
        core, f = self._core, self._fast
        assert core.opponent is not None
        if self.opponent == "chaser":
            bearing = math.atan2(f.by - f.ry[1], f.bx - f.rx[1]) - f.th[1]
            bearing = (bearing + math.pi) % (2 * math.pi) - math.pi
            db = self._deadband
            return LEFT if bearing > db else RIGHT if bearing < -db else FORWARD
        if core.opponent.needs_camera:
            f.store()
            return int(core.opponent.act(core.opponent_view())[0])
        # "random": HeldRandomPolicy's draws, on Python ints (a scalar draw takes the
        # same bits as a draw of size 1, at a quarter of its cost)
        if self._opp_left <= 0:
            o = self.settings.opponent
            self._opp_action = int(core.rng.integers(0, 7))
            self._opp_left = int(core.rng.integers(o.random_hold_min, o.random_hold_max + 1))
        self._opp_left -= 1
        return self._opp_action

    def _step(self, a: int) -> tuple[FloatArray, float, bool, bool, dict[str, Any]]:
        core, f, s = self._core, self._fast, self.settings
        if self._dirty:
            f.load()
            self._dirty = False
        acts = [a, self._opponent_action()] if core.has_opponent else [a]
        collision = f.move_robots(acts)
        rng = core.rng
        if self.task == "explore" and s.explore.roll_interval > 0:
            if rng.random() < s.dt / s.explore.roll_interval:
                ang = rng.uniform(-math.pi, math.pi, 1)
                sp = (1.0 - rng.random(1)) * s.explore.roll_speed_max
                f.bvx = float((sp * np.cos(ang))[0])
                f.bvy = float((sp * np.sin(ang))[0])
        f.roll_ball()
        touched = f.kick()
        goal = f.walls()
        hit = False
        if core.has_opponent:
            hit = touched[1] and self._last_touch == 0
            self._last_touch = 0 if touched[0] else 1 if touched[1] else self._last_touch
        elif touched[0]:
            self._last_touch = 0
        reward, terminated = 0.0, False
        if self.task == "shoot":
            reward, terminated = float(goal), goal
        elif self.task == "pass":
            p = s.passing
            reward = p.collision_reward if collision else p.hit_reward if hit else 0.0
            terminated = collision or hit
        if self.task != "shoot" and goal:
            f.store()
            tasks.place_ball(core.world, self._idx, rng)
            f.load()
        self._t += 1
        core.t[0] = self._t
        core.last_touch[0] = self._last_touch
        truncated = self._t >= self.max_steps and not terminated
        obs = f.observe(rng, core.has_opponent)
        self._needs_reset = terminated or truncated
        info = {"collision": collision, "goal": goal, "hit": hit, "touched": touched[0]}
        return obs, reward, terminated, truncated, info

"""One soccer environment with Gymnasium's shape (a batch of one, no autoreset)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from .settings import InvalidActionError, Settings
from .vec import ActionSpace, _Batch
from .world import action_id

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

    def __init__(self, task: str = "explore", opponent: str | None = None,
                 settings: Settings | None = None, max_steps: int | None = None) -> None:
        self._core = _Batch(1, task, opponent, settings, max_steps, np.random.default_rng())
        self.feature_names = self._core.feature_names
        self.action_space = ActionSpace(7)
        self.settings = self._core.settings
        self.task = self._core.task
        self.opponent = self._core.opponent_name
        self.max_steps = self._core.max_steps
        self._needs_reset = True
        self._idx = np.zeros(1, dtype=np.int64)
        self._act = np.zeros(1, dtype=np.int64)

    @property
    def world(self) -> Any:
        """The world state (a batch of one)."""
        return self._core.world

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[FloatArray, dict[str, Any]]:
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
            if self._core.opponent is not None:
                self._core.opponent.held.rng = self._core.rng
        self._core.reset_envs(self._idx)
        self._needs_reset = False
        return self._core.observe()[0], {}

    def step(self, action: int | tuple[int, int]) -> tuple[FloatArray, float, bool, bool,
                                                            dict[str, Any]]:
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
        self._act[0] = a
        reward, terminated, truncated, info = self._core.step(self._act)
        obs = self._core.observe()[0]
        term, trunc = bool(terminated[0]), bool(truncated[0])
        self._needs_reset = term or trunc
        return obs, float(reward[0]), term, trunc, {k: bool(v[0]) for k, v in info.items()}

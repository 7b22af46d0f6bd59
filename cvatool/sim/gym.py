"""Gymnasium adapter, for when gymnasium is installed (the ``gym`` extra); optional.

>>> from cvatool.sim.gym import register                   # doctest: +SKIP
>>> register()                                              # doctest: +SKIP
>>> env = gymnasium.make("cvatool/Soccer-v0", task="shoot") # doctest: +SKIP

Observations are the simulator's features with "not observed" (NaN) replaced
by ``missing`` (default -100 px, far outside the image), because Gymnasium's
checker compares observations with ``np.allclose`` without ``equal_nan``;
``missing=None`` keeps the NaN, in a :class:`NanBox` (a ``Box`` whose
``contains`` accepts NaN).  The space's bounds are the image widened by 12
sigma of the feature noise, and ``missing`` below that.

Rendering (:mod:`cvatool.sim.render`): ``render_mode="rgb_array"`` makes
``render()`` return the learner's camera image (``camera.height_px`` x
``camera.width_px`` x 3, uint8), ``render_mode="top"`` the top view with the
ball's trail over the last :data:`TRAIL_SECONDS`.  ``gymnasium.make`` also
accepts ``"rgb_array_list"`` and ``"human"`` through its wrappers.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from ..errors import SettingsError
from .env import SoccerEnv
from .render import TRAIL_SECONDS, Renderer
from .settings import Settings

ENV_ID = "cvatool/Soccer-v0"
RENDER_MODES = ("rgb_array", "top")
"""``rgb_array``: the learner's camera image; ``top``: the field from above."""


class NanBox(spaces.Box):
    """A ``Box`` of pixel features in which NaN (not observed) is a valid value."""

    def contains(self, x: Any) -> bool:
        """Whether ``x`` has the right shape and every finite entry lies within the bounds."""
        if not isinstance(x, np.ndarray):
            x = np.asarray(x, dtype=self.dtype)
        if x.shape != self.shape or not np.can_cast(x.dtype, self.dtype):
            return False
        filled = np.where(np.isnan(x), self.low, x)
        return bool(np.all(filled >= self.low) and np.all(filled <= self.high))


class GymSoccerEnv(gymnasium.Env[NDArray[np.float64], np.int64]):
    """:class:`~cvatool.sim.SoccerEnv` as a ``gymnasium.Env``.

    Parameters
    ----------
    task, opponent, settings, max_steps
        As :class:`~cvatool.sim.SoccerEnv`.
    render_mode : {None, "rgb_array", "top"}
        What :meth:`render` returns (:data:`RENDER_MODES`); None renders nothing.
    missing : float or None
        Value of an unobserved feature (None: keep NaN).

    Raises
    ------
    SettingsError
        For an unknown ``render_mode``.
    """

    metadata: dict[str, Any] = {"render_modes": list(RENDER_MODES), "render_fps": 10}

    def __init__(
        self,
        task: str = "shoot",
        opponent: str | None = None,
        settings: Settings | None = None,
        max_steps: int | None = None,
        render_mode: str | None = None,
        missing: float | None = -100.0,
    ) -> None:
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise SettingsError(
                f"render_mode {render_mode!r} is not one of "
                f"{', '.join(map(repr, RENDER_MODES))} (or None)"
            )
        self.env = SoccerEnv(task=task, opponent=opponent, settings=settings, max_steps=max_steps)
        self.render_mode = render_mode
        dt = self.env.settings.dt
        self.metadata = {**type(self).metadata, "render_fps": 1.0 / dt}
        self._renderer = Renderer(self.env.settings) if render_mode is not None else None
        self._trail: deque[tuple[float, float]] | None = (
            deque(maxlen=max(1, round(TRAIL_SECONDS / dt))) if render_mode == "top" else None
        )
        self.action_space = spaces.Discrete(7)
        # the image, widened by 12 sigma of the feature noise
        cam = self.env.settings.camera
        margin = max(1.0, 12 * cam.noise_px)
        is_y = np.array(
            [
                name.rsplit(".", 1)[1].startswith("y") or name.endswith("y")
                for name in self.env.feature_names
            ]
        )
        high = np.where(is_y, cam.height_px, cam.width_px) + margin
        low = np.full(len(high), -margin if missing is None else min(-margin, missing))
        self.observation_space = NanBox(  # type: ignore[assignment]
            low=low, high=high, dtype=np.float64
        )
        self.missing = missing
        self._seeded = False

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float64], dict[str, Any]]:
        """Start an episode (Gymnasium's ``reset``)."""
        super().reset(seed=seed)
        if seed is None and not self._seeded:
            seed = int(self.np_random.integers(2**63 - 1))
        self._seeded = True
        obs, info = self.env.reset(seed=seed, options=options)
        if self._trail is not None:
            self._trail.clear()
            self._trail.append(self.env.snapshot().ball)
        return self._fill(obs), info

    def step(self, action: Any) -> tuple[NDArray[np.float64], float, bool, bool, dict[str, Any]]:
        """Advance one step (Gymnasium's ``step``)."""
        obs, reward, terminated, truncated, info = self.env.step(int(action))
        if self._trail is not None:
            self._trail.append(self.env.snapshot().ball)
        return self._fill(obs), reward, terminated, truncated, info

    def render(self) -> NDArray[np.uint8] | None:  # type: ignore[override]
        """The picture of ``render_mode`` (Gymnasium's ``render``); None without one.

        Returns
        -------
        ndarray of uint8, shape (rows, columns, 3), or None
            A new array at each call.
        """
        if self._renderer is None:
            gymnasium.logger.warn(
                "render() called without a render_mode: pass "
                f"render_mode={RENDER_MODES[0]!r} or {RENDER_MODES[1]!r}"
            )
            return None
        snap = self.env.snapshot()
        if self.render_mode == "rgb_array":
            return self._renderer.camera(snap)
        return self._renderer.top(snap, list(self._trail or ()))

    def _fill(self, obs: NDArray[np.float64]) -> NDArray[np.float64]:
        if self.missing is None:
            return obs
        return np.where(np.isnan(obs), self.missing, obs)


def register(env_id: str = ENV_ID) -> None:
    """Register :class:`GymSoccerEnv` with gymnasium under ``env_id`` (idempotent)."""
    if env_id not in gymnasium.registry:
        gymnasium.register(id=env_id, entry_point="cvatool.sim.gym:GymSoccerEnv")

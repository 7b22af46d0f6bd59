"""The 7 actions of a robot and the arc each one drives in one step.

The kinematics (4-wheel steering, the exact arc of a step) are described in
:mod:`cvatool.sim.world`, which re-exports every name here.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from .settings import InvalidActionError, RobotSettings, Settings

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

ACTIONS: IntArray = np.array(
    [(1, 0), (1, 1), (1, -1), (0, 0), (-1, 0), (-1, 1), (-1, -1)], dtype=np.int64
)
"""The 7 actions as ``(v, phi)`` rows; the row index is the action id."""
ACTIONS.setflags(write=False)
STOP = 3
"""Id of the action ``(0, 0)``."""


def action_id(v: int, phi: int) -> int:
    """Return the id of the command ``(v, phi)``.

    Raises
    ------
    InvalidActionError
        For ``(0, +-1)`` (the robot cannot steer standing still) or values
        outside {-1, 0, 1}.
    """
    if v not in (-1, 0, 1) or phi not in (-1, 0, 1):
        raise InvalidActionError(f"command (v, phi) = ({v}, {phi}): v and phi must be -1, 0 or 1")
    if v == 0 and phi != 0:
        raise InvalidActionError(
            f"command (v, phi) = ({v}, {phi}) does not exist: the robot cannot steer "
            "while stopped; the 7 actions are (1,0) (1,1) (1,-1) (0,0) (-1,0) (-1,1) (-1,-1)"
        )
    hits = np.nonzero((ACTIONS[:, 0] == v) & (ACTIONS[:, 1] == phi))[0]
    return int(hits[0])


def check_actions(actions: object, n: int) -> IntArray:
    """Validate a batch of action ids.

    Parameters
    ----------
    actions : array_like of int, shape (n,)
    n : int
        The batch size.

    Raises
    ------
    InvalidActionError
        On a wrong shape, a non-integer or an id outside 0..6.
    """
    a = np.asarray(actions)
    if a.shape != (n,):
        raise InvalidActionError(f"expected {n} action ids, got an array of shape {a.shape}")
    if a.dtype.kind not in "iu":
        if a.dtype.kind == "f" and np.all(np.isfinite(a)) and np.all(a == np.round(a)):
            a = a.astype(np.int64)
        else:
            raise InvalidActionError(f"action ids must be integers 0..6, got dtype {a.dtype}")
    if n and (a.min() < 0 or a.max() > 6):
        bad = a[(a < 0) | (a > 6)][0]
        raise InvalidActionError(f"action id {bad} is not one of the 7 actions 0..6")
    return a.astype(np.int64, copy=False)


def arc_table(
    s: Settings, robot: RobotSettings | None = None
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Displacement of one step of each action in the robot's own frame.

    Parameters
    ----------
    s : Settings
        For ``dt`` (and the kinematics when ``robot`` is not given).
    robot : RobotSettings, optional
        The kinematics; default ``s.robot`` (the learner's; the opponent's is
        ``s.opponent_robot()``).

    Returns
    -------
    forward, left, dtheta : ndarray, shape (7,)
        Metres ahead, metres to the left and heading change (rad) after ``dt``.
    """
    r = s.robot if robot is None else robot
    speed = ACTIONS[:, 0] * r.speed
    omega = 2 * np.abs(speed) * np.tan(ACTIONS[:, 1] * math.radians(r.steer_deg))
    omega /= r.wheelbase
    dth = omega * s.dt
    turning = np.abs(omega) > 1e-12
    w = np.where(turning, omega, 1.0)
    forward = np.where(turning, speed / w * np.sin(dth), speed * s.dt)
    left = np.where(turning, speed / w * (1 - np.cos(dth)), 0.0)
    return forward, left, dth

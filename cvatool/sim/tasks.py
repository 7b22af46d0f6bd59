"""The tasks: where an episode starts, what it rewards, when it ends.

``explore``
    Logs for identification.  Learner, opponent and ball are placed uniformly
    at random (robots at least ``0.3 m`` from the walls and ``0.5 m`` apart, the
    ball at rest at least ``0.35 m`` from each robot).  Each step the ball is
    rolled with probability ``dt / explore.roll_interval`` (a uniform direction
    and a speed uniform in ``(0, explore.roll_speed_max]``); otherwise it moves
    only when a robot kicks it.  Reward 0, nothing terminates; truncated after
    ``explore.max_steps`` (``--steps``).
``shoot``
    The learner starts ``shoot.distance_min``..``distance_max`` from the goal's
    centre, within ``shoot.bearing_max_deg`` of the goal's axis (less where
    needed to stay 0.25 m from the side walls), heading at the
    goal +- ``shoot.heading_spread_deg``.  The ball starts ``shoot.ball_start``
    in front of the goal line (lateral position uniform within
    +-``ball_start_spread``) and is rolled towards a point ``P`` beside the
    learner's start: the ball's line passes ``offset_min``..``offset_max`` from
    the start on a random side, ``P`` being its closest point; its speed
    ``sqrt(2 a (|P - ball| + d))``, with ``d`` uniform in
    ``overshoot_min``..``overshoot_max``, would stop it ``d`` behind ``P``
    (docs/notes.md, note 13: rolled straight at the learner, position alone decides the
    task).  Reward 1 and terminated when the ball enters the goal; truncated
    after ``shoot.max_steps``.
``pass``
    Placed as ``explore`` (the partner is the opponent, default ``chaser``), with
    the ball at least ``passing.ball_distance_min`` from the learner.
    Reward ``passing.hit_reward`` when the ball, last touched by the learner,
    touches the partner; ``passing.collision_reward`` when the learner and
    the partner collide (this wins if both happen in one step); terminated on
    either; truncated after ``passing.max_steps``.

In ``explore`` and ``pass`` a goal puts the ball back at a random place, at rest.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..errors import OptionError, SettingsError
from .settings import Settings
from .world import World

TASKS = ("explore", "shoot", "pass")
FORMER_TASKS: dict[str, tuple[str, ...]] = {
    "shoot": (
        "shoot.distance_min=1.0",
        "shoot.distance_max=2.0",
        "shoot.bearing_max_deg=40",
        "shoot.offset_min=0.4",
        "shoot.offset_max=0.8",
    ),
    "pass": ("passing.ball_distance_min=0.35", "passing.max_steps=300"),
}
"""``--set`` overrides that give back the former tasks (docs/learning-experiments.md)."""
DEFAULT_OPPONENT = {"explore": "random", "shoot": "none", "pass": "chaser"}
"""The opponent each task has when none is given."""

IntArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

WALL_MARGIN = 0.3
ROBOT_GAP = 0.5
BALL_GAP = 0.35


def check_task(task: str) -> str:
    """Return ``task`` if valid.

    Raises
    ------
    OptionError
        Naming the valid tasks.
    """
    if task not in TASKS:
        raise OptionError(
            "task", task, TASKS, f"unknown task {task!r}; use one of {', '.join(TASKS)}"
        )
    return task


def max_steps(task: str, s: Settings) -> int:
    """The truncation length of ``task`` under settings ``s``."""
    return {
        "explore": s.explore.max_steps,
        "shoot": s.shoot.max_steps,
        "pass": s.passing.max_steps,
    }[task]


def _uniform_xy(
    rng: np.random.Generator, k: int, s: Settings, margin: float
) -> tuple[FloatArray, FloatArray]:
    xw = s.field.length / 2 - margin
    yw = s.field.width / 2 - margin
    return rng.uniform(-xw, xw, k), rng.uniform(-yw, yw, k)


def _far_from(
    rng: np.random.Generator,
    s: Settings,
    margin: float,
    others: list[tuple[FloatArray, FloatArray]],
    gap: float,
    first_gap: float | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Uniform positions at least ``gap`` from every point of ``others`` (rejection).

    ``first_gap``, when given, replaces ``gap`` for the first of ``others``.
    """
    k = others[0][0].shape[0] if others else 0
    x, y = _uniform_xy(rng, k, s, margin)
    for _ in range(1000):
        bad = np.zeros(k, dtype=bool)
        for i, (ox, oy) in enumerate(others):
            g = first_gap if (i == 0 and first_gap is not None) else gap
            bad |= (x - ox) ** 2 + (y - oy) ** 2 < g * g
        nb = int(bad.sum())
        if not nb:
            return x, y
        x[bad], y[bad] = _uniform_xy(rng, nb, s, margin)
    raise SettingsError("cannot place the robots and the ball apart: the field is too small")


def place_ball(
    world: World, idx: IntArray, rng: np.random.Generator, learner_gap: float = BALL_GAP
) -> None:
    """Put the ball at rest at random places away from the robots, in ``idx``.

    At least :data:`BALL_GAP` from each robot, and ``learner_gap`` from the learner.
    """
    s = world.settings
    others = [(world.rx[idx, r], world.ry[idx, r]) for r in range(world.n_robots)]
    x, y = _far_from(
        rng, s, s.ball.radius + 0.1, others, BALL_GAP, first_gap=max(learner_gap, BALL_GAP)
    )
    z = np.zeros(len(idx))
    world.set_ball(idx, x, y, z, z)


def reset(task: str, world: World, idx: IntArray, rng: np.random.Generator) -> None:
    """Draw the initial state of the environments ``idx`` for ``task``."""
    s = world.settings
    k = len(idx)
    if k == 0:
        return
    if task == "shoot":
        _reset_shoot(world, idx, rng)
        return
    x, y = _uniform_xy(rng, k, s, WALL_MARGIN)
    world.set_robot(idx, 0, x, y, rng.uniform(-math.pi, math.pi, k))
    if world.n_robots == 2:
        ox, oy = _far_from(rng, s, WALL_MARGIN, [(x, y)], ROBOT_GAP)
        world.set_robot(idx, 1, ox, oy, rng.uniform(-math.pi, math.pi, k))
    place_ball(world, idx, rng, s.passing.ball_distance_min if task == "pass" else BALL_GAP)


def _reset_shoot(world: World, idx: IntArray, rng: np.random.Generator) -> None:
    s = world.settings
    sh, k = s.shoot, len(idx)
    gx = s.field.length / 2
    ylim = s.field.width / 2 - 0.25
    d = rng.uniform(sh.distance_min, sh.distance_max, k)
    # within bearing_max_deg of the goal's axis, and 0.25 m from the side walls
    spread = np.minimum(math.radians(sh.bearing_max_deg), np.arcsin(np.minimum(1.0, ylim / d)))
    bearing = rng.uniform(-1, 1, k) * spread
    x = gx - d * np.cos(bearing)
    y = d * np.sin(bearing)
    heading = np.arctan2(-y, gx - x) + rng.uniform(-1, 1, k) * math.radians(sh.heading_spread_deg)
    world.set_robot(idx, 0, x, y, heading)
    bx = np.full(k, gx - sh.ball_start)
    by = rng.uniform(-sh.ball_start_spread, sh.ball_start_spread, k)
    # the ball's line passes at distance `off` from the start S; P = its closest point
    sx, sy = x - bx, y - by
    dist_s = np.hypot(sx, sy)
    side = np.where(rng.random(k) < 0.5, -1.0, 1.0)
    off = rng.uniform(sh.offset_min, sh.offset_max, k)
    alpha = side * np.arcsin(np.minimum(off / dist_s, 1.0))
    ca, sa = np.cos(alpha), np.sin(alpha)
    dx = (ca * sx - sa * sy) / dist_s
    dy = (sa * sx + ca * sy) / dist_s
    over = rng.uniform(sh.overshoot_min, sh.overshoot_max, k)
    speed = np.sqrt(2 * s.ball.friction * (dist_s * ca + over))
    world.set_ball(idx, bx, by, speed * dx, speed * dy)
    if world.n_robots == 2:
        ox, oy = _far_from(rng, s, WALL_MARGIN, [(x, y), (bx, by)], ROBOT_GAP)
        world.set_robot(idx, 1, ox, oy, rng.uniform(-math.pi, math.pi, len(idx)))


def random_rolls(world: World, rng: np.random.Generator) -> None:
    """``explore``: roll the ball at random, about once per ``explore.roll_interval``."""
    e, n = world.settings.explore, world.n
    if e.roll_interval <= 0:
        return
    roll = rng.random(n) < world.settings.dt / e.roll_interval
    k = int(roll.sum())
    if k:
        ang = rng.uniform(-math.pi, math.pi, k)
        sp = (1.0 - rng.random(k)) * e.roll_speed_max
        world.bvx[roll] = sp * np.cos(ang)
        world.bvy[roll] = sp * np.sin(ang)


def rewards(
    task: str, s: Settings, goal: BoolArray, hit: BoolArray, collision: BoolArray
) -> tuple[FloatArray, BoolArray]:
    """Reward and termination of one step.

    Parameters
    ----------
    task : str
    s : Settings
    goal, hit, collision : ndarray of bool, shape (B,)
        Ball in the goal; ball (last touched by the learner) touched the partner;
        learner and opponent collided.

    Returns
    -------
    reward : ndarray, shape (B,)
    terminated : ndarray of bool, shape (B,)
    """
    n = goal.shape[0]
    if task == "shoot":
        return goal.astype(np.float64), goal.copy()
    if task == "pass":
        p = s.passing
        reward = np.where(collision, p.collision_reward, np.where(hit, p.hit_reward, 0.0))
        return reward, collision | hit
    return np.zeros(n), np.zeros(n, dtype=bool)

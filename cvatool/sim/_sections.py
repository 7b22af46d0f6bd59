"""The sections of the simulator's settings: the field, the robots, the camera, the tasks.

Each is a frozen dataclass of :class:`~cvatool.sim.settings.Settings`, whose
attribute name is the first part of a dotted ``--set`` key (``ball.friction``);
units as in :mod:`cvatool.sim.settings`.  Import them from there.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class FieldSettings:
    """The field, the goal and the white line."""

    length: float = 4.0
    """Field length along x (m); the goal is in the wall at x = +length/2."""
    width: float = 2.6
    """Field width along y (m)."""
    goal_width: float = 1.0
    """Width of the goal mouth (m), centred on y = 0."""
    goal_height: float = 0.3
    """Height of the goal (m)."""
    line_length: float = 1.0
    """Length of the white floor line (m), parallel to the goal, centred on y = 0."""
    line_distance: float = 0.5
    """Distance of the line in front of the goal (m)."""


@dataclass(frozen=True)
class RobotSettings:
    """The body and the 4-wheel-steering kinematics (learner and opponent alike).

    ``opponent.speed`` and ``opponent.steer_deg``, when set, replace ``speed`` and
    ``steer_deg`` for the opponent only (:meth:`~cvatool.sim.settings.Settings.opponent_robot`).
    """

    wheelbase: float = 0.2
    """Wheelbase L (m)."""
    length: float = 0.3
    """Body length (m), along the heading."""
    width: float = 0.2
    """Body width (m)."""
    height: float = 0.25
    """Body height (m); it occludes what lies behind it; the markers sit on top."""
    speed: float = 0.3
    """Speed at |v| = 1 (m/s)."""
    steer_deg: float = 10.0
    """Steering angle of the wheels at |phi| = 1 (degrees)."""
    marker_offset: float = 0.1
    """Distance of the front and rear yellow markers from the body centre (m)."""
    collision_radius: float = 0.15
    """Robots collide as discs of this radius (m) (half the body length)."""
    lag: float = 0.0
    """Actuator lag (s): the time constant with which the actual speed and wheel angle
    follow the command (first order); 0 = they follow at once."""
    slip_speed: float = 0.0
    """Wheel slip: relative standard deviation of a slowly varying factor on the speed."""
    slip_yaw: float = 0.0
    """Lateral slip: relative standard deviation of a slowly varying factor on the yaw rate."""
    slip_time: float = 1.0
    """Correlation time (s) of the slip factors (Ornstein-Uhlenbeck processes)."""
    collision_rule: str = "cancel-approach"
    """What a collision does to the moves (:data:`COLLISION_RULES`).

    ``cancel-approach``: only the part of a robot's translation that approaches
    the other is cancelled (learner first); it keeps its turn, so it can turn
    away and drive off.  ``cancel-both``: both moves are cancelled whole (the
    former world's rule; it locks an opponent that keeps turning into the
    learner, since car steering turns only while driving).
    """


@dataclass(frozen=True)
class CameraSettings:
    """The pinhole camera on each robot, at the body centre."""

    height: float = 0.4
    """Height of the optical centre above the floor (m)."""
    tilt_deg: float = -26.0
    """Tilt of the optical axis (degrees, negative = looking down)."""
    fov_h_deg: float = 67.0
    """Horizontal visual angle (degrees)."""
    fov_v_deg: float = 60.0
    """Vertical visual angle (degrees)."""
    width_px: int = 256
    """Image width (px)."""
    height_px: int = 240
    """Image height (px)."""
    noise_px: float = 0.5
    """Standard deviation of the Gaussian noise added to every feature (px)."""


@dataclass(frozen=True)
class BallSettings:
    """The ball."""

    radius: float = 0.1
    """Radius (m)."""
    friction: float = 0.1
    """Rolling-friction deceleration (m/s^2)."""
    wall_restitution: float = 0.6
    """Coefficient of restitution on the walls."""
    kick_restitution: float = 0.8
    """Coefficient of restitution on a robot's body (a kick)."""


@dataclass(frozen=True)
class ExploreSettings:
    """Task ``explore``: random exploration, logs for identification."""

    max_steps: int = 2000
    """Steps per episode (``--steps`` overrides it)."""
    hold_min: int = 2
    """The learner's random action is held at least this many steps."""
    hold_max: int = 8
    """... and at most this many steps."""
    roll_interval: float = 20.0
    """Mean time between random rolls of the ball (s); 0 disables them."""
    roll_speed_max: float = 0.8
    """A random roll gives the ball a speed uniform in (0, roll_speed_max] (m/s)."""
    speed: float | None = 0.075
    """The identification gait: the learner's speed at |v| = 1 in ``explore`` (m/s).

    None: ``robot.speed`` (the task gait).  0.075 m/s (a quarter of the task
    gait) moves the learner 1.5 cm a frame, so that stationary things stay within
    about a pixel of a model linear in u (paper: l = 1); a model identified at
    this gait does not describe the learner's motion at the task gait (see the
    README's trade-off table).
    """
    steer_deg: float | None = 5.0
    """The identification gait's wheel angle at |phi| = 1 (degrees); None: ``robot.steer_deg``.

    5 degrees: the learner turns 0.75 degrees a frame (at 0.075 m/s).
    """


@dataclass(frozen=True)
class ShootSettings:
    """Task ``shoot``: the ball is rolled from near the goal past the learner."""

    max_steps: int = 300
    """Truncation (steps)."""
    distance_min: float = 1.4
    """The learner starts at least this far from the goal's centre (m) (formerly 1.0)."""
    distance_max: float = 2.0
    """... and at most this far (m)."""
    bearing_max_deg: float = 25.0
    """The start lies within this angle of the goal's axis, seen from the goal (degrees)
    (formerly 40)."""
    heading_spread_deg: float = 20.0
    """The start heading is towards the goal +- this (degrees, uniform)."""
    ball_start: float = 0.3
    """The ball starts this far in front of the goal line (m)..."""
    ball_start_spread: float = 0.3
    """... at a lateral position uniform in +- this (m)."""
    offset_min: float = 0.3
    """The ball passes at least this far beside the learner's start (m) (formerly 0.4)..."""
    offset_max: float = 0.6
    """... and at most this far, on a random side (m) (formerly 0.8)."""
    overshoot_min: float = 0.3
    """Its speed would stop it at least this far behind that point (m)..."""
    overshoot_max: float = 0.8
    """... and at most this far (m)."""


@dataclass(frozen=True)
class PassSettings:
    """Task ``pass``: kick the ball into the partner, do not hit it."""

    max_steps: int = 150
    """Truncation (steps): 30 s at dt = 0.2 s (formerly 300)."""
    hit_reward: float = 1.0
    """Reward when the ball, last kicked by the learner, hits the partner."""
    collision_reward: float = -0.8
    """Reward when the learner collides with the partner."""
    ball_distance_min: float = 1.0
    """The ball starts at least this far from the learner (m), and 0.35 m from the partner
    (formerly 0.35: the partner, chasing the ball, then brought it to a random
    learner in 12 % of the episodes)."""


@dataclass(frozen=True)
class OpponentSettings:
    """The opponent's (or partner's) fixed strategies."""

    random_hold_min: int = 1
    """Strategy ``random``: a random action held at least this many steps..."""
    random_hold_max: int = 5
    """... and at most this many."""
    chaser_deadband_deg: float = 5.0
    """Strategy ``chaser``: drive straight when the ball's bearing is within +- this."""
    speed: float | None = None
    """The opponent's speed at |v| = 1 (m/s); None (the default): ``robot.speed``."""
    steer_deg: float | None = None
    """The opponent's steering angle at |phi| = 1 (degrees); None: ``robot.steer_deg``."""


COLLISION_RULES: tuple[str, ...] = ("cancel-approach", "cancel-both")
"""The values of ``robot.collision_rule``; the first is the default."""

"""The simulator's settings: one frozen dataclass tree, SI units, dotted ``--set`` keys.

Every default is the simulator's specification (see docs/notes.md, notes 2, 8,
10 and 13 for why).  Lengths are in metres, times in seconds, speeds in m/s,
accelerations in m/s^2, image quantities in pixels; angles are given in
degrees and say so in their name (``*_deg``), because that is how the paper
states them.

World frame: origin at the field's centre, ``x`` towards the goal (the goal is
in the wall at ``x = field.length / 2``), ``y`` to the left when facing the
goal, ``z`` up; a heading ``theta`` is measured from ``+x``, counter-clockwise.

Examples
--------
>>> s = Settings().with_overrides(["ball.friction=0.2", "camera.noise_px=1"])
>>> s.ball.friction, s.camera.noise_px
(0.2, 1.0)
"""

from __future__ import annotations

import dataclasses
import difflib
import json
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from ..errors import InvalidActionError as InvalidActionError  # re-exported: world, env
from ..errors import SettingsError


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
    ``steer_deg`` for the opponent only (:meth:`Settings.opponent_robot`).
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


@dataclass(frozen=True)
class Settings:
    """Every parameter of the simulated world, in SI units.

    Nested sections give the dotted keys of ``--set`` (``ball.friction``,
    ``camera.noise_px``, ``dt``, ...).  Instances are immutable; derive new
    ones with :meth:`with_overrides`.
    """

    dt: float = 0.2
    """One step = one camera frame (s).

    0.2 s (5 frames/s; 0.1 s in the former world): per frame the opponent then moves
    6 cm and turns 6 degrees against the learner's 1.5 cm and 0.75 degrees at the
    identification gait (``explore.speed``), which gives the random walk a
    one-step error far above the circling opponents' (``docs/reproduction-variants.md``).
    """
    field: FieldSettings = dataclasses.field(default_factory=FieldSettings)
    robot: RobotSettings = dataclasses.field(default_factory=RobotSettings)
    camera: CameraSettings = dataclasses.field(default_factory=CameraSettings)
    ball: BallSettings = dataclasses.field(default_factory=BallSettings)
    explore: ExploreSettings = dataclasses.field(default_factory=ExploreSettings)
    shoot: ShootSettings = dataclasses.field(default_factory=ShootSettings)
    passing: PassSettings = dataclasses.field(default_factory=PassSettings)
    opponent: OpponentSettings = dataclasses.field(default_factory=OpponentSettings)

    def to_dict(self) -> dict[str, Any]:
        """Return the settings as nested plain dicts.

        ``opponent.speed`` and ``opponent.steer_deg`` left unset (None, their
        default) are omitted, so that the settings of logs written before they
        existed stay the same; the other optional keys are written even as None
        (``null``), since None is not their default.
        """
        d = dataclasses.asdict(self)
        for section, name in (k.split(".") for k in _OMITTED_WHEN_NONE):
            if d[section][name] is None:
                del d[section][name]
        return d

    def to_json(self) -> str:
        """Return the settings as a JSON document (sorted keys, deterministic)."""
        return json.dumps(self.to_dict(), sort_keys=True)

    def opponent_robot(self) -> RobotSettings:
        """The opponent's kinematics: ``robot`` with ``opponent.speed/steer_deg`` where set."""
        o, r = self.opponent, self.robot
        if o.speed is None and o.steer_deg is None:
            return r
        return dataclasses.replace(
            r,
            speed=r.speed if o.speed is None else o.speed,
            steer_deg=r.steer_deg if o.steer_deg is None else o.steer_deg,
        )

    def learner_robot(self, task: str) -> RobotSettings:
        """The learner's kinematics in ``task``: ``robot``, with the explore gait in ``explore``."""
        e, r = self.explore, self.robot
        if task != "explore" or (e.speed is None and e.steer_deg is None):
            return r
        return dataclasses.replace(
            r,
            speed=r.speed if e.speed is None else e.speed,
            steer_deg=r.steer_deg if e.steer_deg is None else e.steer_deg,
        )

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Settings:
        """Build settings from (possibly partial) nested dicts, as :meth:`to_dict` writes.

        Raises
        ------
        SettingsError
            On an unknown key or a value of the wrong type.
        """
        flat: dict[str, Any] = {}

        def walk(prefix: str, node: Mapping[str, Any]) -> None:
            for k, v in node.items():
                key = f"{prefix}{k}"
                if isinstance(v, Mapping):
                    walk(key + ".", v)
                else:
                    flat[key] = v

        walk("", d)
        return cls().with_overrides(flat)

    def with_overrides(self, overrides: Mapping[str, Any] | Iterable[str]) -> Settings:
        """Return a copy with some values replaced.

        Parameters
        ----------
        overrides : mapping of str to value, or iterable of ``"key=value"`` strings
            Dotted keys (``"ball.friction"``); string values are parsed by the
            field's type (``int``, ``float``).

        Raises
        ------
        SettingsError
            On an unknown key, a malformed ``key=value`` or a value that is not of
            the field's type; the message names the key and lists the valid ones.
        """
        pairs = _pairs(overrides)
        out: Settings = self
        for key, raw in pairs:
            out = _replace_path(out, key.split("."), raw, key)
        out.validate()
        return out

    def validate(self) -> None:
        """Check the values that the physics needs to be positive or ordered.

        Raises
        ------
        SettingsError
            Naming the first offending key.
        """
        positive = {
            "dt": self.dt,
            "field.length": self.field.length,
            "field.width": self.field.width,
            "robot.wheelbase": self.robot.wheelbase,
            "robot.length": self.robot.length,
            "robot.width": self.robot.width,
            "camera.height": self.camera.height,
            "camera.width_px": self.camera.width_px,
            "camera.height_px": self.camera.height_px,
            "ball.radius": self.ball.radius,
            "explore.max_steps": self.explore.max_steps,
            "shoot.max_steps": self.shoot.max_steps,
            "passing.max_steps": self.passing.max_steps,
        }
        for key, value in positive.items():
            if not value > 0:
                raise SettingsError(f"setting {key} must be > 0, got {value}")
        for key, value in {
            "ball.friction": self.ball.friction,
            "camera.noise_px": self.camera.noise_px,
            "explore.roll_interval": self.explore.roll_interval,
        }.items():
            if not value >= 0:
                raise SettingsError(f"setting {key} must be >= 0, got {value}")
        ordered = [
            ("explore.hold_min", self.explore.hold_min, "explore.hold_max", self.explore.hold_max),
            (
                "opponent.random_hold_min",
                self.opponent.random_hold_min,
                "opponent.random_hold_max",
                self.opponent.random_hold_max,
            ),
            (
                "shoot.distance_min",
                self.shoot.distance_min,
                "shoot.distance_max",
                self.shoot.distance_max,
            ),
            ("shoot.offset_min", self.shoot.offset_min, "shoot.offset_max", self.shoot.offset_max),
            (
                "shoot.overshoot_min",
                self.shoot.overshoot_min,
                "shoot.overshoot_max",
                self.shoot.overshoot_max,
            ),
        ]
        for k1, v1, k2, v2 in ordered:
            if not 0 < v1 <= v2:
                raise SettingsError(f"settings need 0 < {k1} <= {k2}, got {v1} and {v2}")
        for sec, o in (("opponent", self.opponent), ("explore", self.explore)):
            if not (o.speed is None or (math.isfinite(o.speed) and o.speed >= 0)):
                raise SettingsError(f"setting {sec}.speed must be >= 0 or none, got {o.speed}")
            if not (o.steer_deg is None or abs(o.steer_deg) < 90):
                raise SettingsError(
                    f"setting {sec}.steer_deg must lie in (-90, 90) or be none, got {o.steer_deg}"
                )
        r = self.robot
        for key, value in (
            ("robot.lag", r.lag),
            ("robot.slip_speed", r.slip_speed),
            ("robot.slip_yaw", r.slip_yaw),
        ):
            if not (math.isfinite(value) and value >= 0):
                raise SettingsError(f"setting {key} must be >= 0, got {value}")
        if not (math.isfinite(r.slip_time) and r.slip_time > 0):
            raise SettingsError(f"setting robot.slip_time must be > 0, got {r.slip_time}")
        if self.robot.collision_rule not in COLLISION_RULES:
            raise SettingsError(
                f"setting robot.collision_rule must be one of "
                f"{', '.join(COLLISION_RULES)}, got {self.robot.collision_rule!r}"
            )
        cam = self.camera
        if not (0 < cam.fov_h_deg < 180 and 0 < cam.fov_v_deg < 180):
            raise SettingsError("camera.fov_h_deg and camera.fov_v_deg must lie in (0, 180)")


COLLISION_RULES: tuple[str, ...] = ("cancel-approach", "cancel-both")
"""The values of ``robot.collision_rule``; the first is the default."""


UNITS: dict[str, str] = {
    "timestamp": "ns",
    "u.v": "1 (in {-1, 0, 1}; x robot.speed m/s)",
    "u.phi": "1 (in {-1, 0, 1}; turn direction, x robot.steer_deg)",
    "y.*": "px (image coordinates, origin top-left, x right, y down)",
    "reward": "1",
    "settings": "SI (m, s, m/s, m/s^2); *_deg in degrees; *_px in pixels",
}
"""Units of the log's columns, written into the log's metadata as JSON."""


def valid_keys() -> list[str]:
    """Return every dotted key that ``--set`` accepts, sorted."""
    keys: list[str] = []

    def walk(prefix: str, cls: type) -> None:
        for f in dataclasses.fields(cls):
            t = f.type if isinstance(f.type, type) else _SECTION_TYPES.get(str(f.type))
            if t is not None and dataclasses.is_dataclass(t):
                walk(f"{prefix}{f.name}.", t)
            else:
                keys.append(f"{prefix}{f.name}")

    walk("", Settings)
    return sorted(keys)


_SECTION_TYPES: dict[str, type] = {
    c.__name__: c
    for c in (
        FieldSettings,
        RobotSettings,
        CameraSettings,
        BallSettings,
        ExploreSettings,
        ShootSettings,
        PassSettings,
        OpponentSettings,
    )
}
_SCALAR_TYPES: dict[str, type] = {"float": float, "int": int, "str": str, "bool": bool}
_OPTIONAL_TYPES: dict[str, type] = {"float | None": float}
_NONE_WORDS = ("none", "null", "")

OPTIONAL_KEYS: tuple[str, ...] = (
    "opponent.speed",
    "opponent.steer_deg",
    "explore.speed",
    "explore.steer_deg",
)
"""Keys whose value may be None (``--set opponent.speed=none``): "as ``robot.*``"."""
_OMITTED_WHEN_NONE = ("opponent.speed", "opponent.steer_deg")


def _pairs(overrides: Mapping[str, Any] | Iterable[str]) -> list[tuple[str, Any]]:
    if isinstance(overrides, Mapping):
        return [(str(k), v) for k, v in overrides.items()]
    pairs: list[tuple[str, Any]] = []
    for item in overrides:
        key, sep, value = str(item).partition("=")
        if not sep or not key.strip():
            raise SettingsError(f"a setting override is key=value, got {item!r}")
        pairs.append((key.strip(), value.strip()))
    return pairs


def _replace_path(obj: Any, path: list[str], raw: Any, key: str) -> Any:
    fields = {f.name: f for f in dataclasses.fields(obj)}
    name = path[0]
    if name not in fields:
        raise SettingsError(_unknown(key))
    current = getattr(obj, name)
    if dataclasses.is_dataclass(current):
        if len(path) == 1:
            raise SettingsError(
                f"setting {key!r} is a section; give one of its keys, "
                f"e.g. {key}.{dataclasses.fields(current)[0].name}"
            )
        return dataclasses.replace(obj, **{name: _replace_path(current, path[1:], raw, key)})
    if len(path) > 1:
        raise SettingsError(_unknown(key))
    declared = str(fields[name].type)
    if declared in _OPTIONAL_TYPES:
        if raw is None or (isinstance(raw, str) and raw.strip().lower() in _NONE_WORDS):
            return dataclasses.replace(obj, **{name: None})
        return dataclasses.replace(obj, **{name: _coerce(raw, _OPTIONAL_TYPES[declared], key)})
    typ = _SCALAR_TYPES.get(declared, type(current))
    return dataclasses.replace(obj, **{name: _coerce(raw, typ, key)})


def _unknown(key: str) -> str:
    keys = valid_keys()
    close = difflib.get_close_matches(key, keys, n=1)
    hint = f" (did you mean {close[0]}?)" if close else ""
    return f"unknown setting {key!r}{hint}; valid keys: {', '.join(keys)}"


def _coerce(raw: Any, typ: type, key: str) -> Any:
    try:
        if typ is int:
            if isinstance(raw, bool):
                raise ValueError
            if isinstance(raw, float):
                if not raw.is_integer():
                    raise ValueError
                return int(raw)
            return int(raw)
        if typ is float:
            if isinstance(raw, bool):
                raise ValueError
            value = float(raw)
            if value != value:  # NaN
                raise ValueError
            return value
        return typ(raw)
    except (TypeError, ValueError):
        raise SettingsError(f"setting {key!r} expects {typ.__name__}, got {raw!r}") from None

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
from ._sections import COLLISION_RULES as COLLISION_RULES
from ._sections import BallSettings as BallSettings
from ._sections import CameraSettings as CameraSettings
from ._sections import ExploreSettings as ExploreSettings
from ._sections import FieldSettings as FieldSettings
from ._sections import OpponentSettings as OpponentSettings
from ._sections import PassSettings as PassSettings
from ._sections import RobotSettings as RobotSettings
from ._sections import ShootSettings as ShootSettings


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

"""The world and its camera in Foxglove's schemas: frames, calibration, ``/tf``, ``/scene``.

The frame ids, the learner camera's foxglove.CameraCalibration, the
foxglove.FrameTransforms of a step and the constant foxglove.SceneUpdate (in
the renderer's colours and sizes), with the message parts the other builders
share (:func:`stamp`, :func:`rgba`).  :mod:`cvatool.sim.foxglove` documents
the topics and frames and re-exports the public names.
"""

from __future__ import annotations

import math
from functools import cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .camera import MARKER_LIFT, CameraGeometry
from .render import COLOURS, LINE_WIDTH, MARKER_RADIUS, WALL_HEIGHT, Snapshot
from .settings import FieldSettings, Settings

Message = dict[str, Any]

WORLD, LEARNER, AGENT, BALL, CAMERA = "world", "learner", "agent", "ball", "learner_camera"
"""Frame ids."""


def stamp(t_ns: int) -> dict[str, int]:
    """Foxglove's ``time`` of a timestamp in nanoseconds (>= 0)."""
    if t_ns < 0:
        raise ValueError(f"a Foxglove timestamp cannot be negative, got {t_ns} ns")
    sec, nsec = divmod(int(t_ns), 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def rgba(rgb: tuple[float, float, float], a: float = 1.0) -> dict[str, float]:
    """Foxglove's ``Color`` of red, green, blue in [0, 1] and opacity ``a``."""
    return {"r": rgb[0], "g": rgb[1], "b": rgb[2], "a": a}


def _rgb(name: str) -> tuple[float, float, float]:
    r, g, b = COLOURS[name]
    return (r / 255, g / 255, b / 255)


def _quaternion(m: NDArray[np.float64]) -> dict[str, float]:
    """Unit quaternion of a rotation matrix (Shepperd's method, w >= 0)."""
    tr = float(np.trace(m))
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = (0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s)
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k])
        v = [0.0, 0.0, 0.0]
        v[i] = 0.25 * s
        v[j] = (m[j, i] + m[i, j]) / s
        v[k] = (m[k, i] + m[i, k]) / s
        q = ((m[k, j] - m[j, k]) / s, v[0], v[1], v[2])
    w, x, y, z = q
    if w < 0:
        w, x, y, z = -w, -x, -y, -z
    return {"x": float(x), "y": float(y), "z": float(z), "w": float(w)}


def camera_in_body(geom: CameraGeometry) -> NDArray[np.float64]:
    """Columns: the optical frame's axes in the robot's body frame (x ahead, y left, z up).

    From :func:`cvatool.sim.camera.project`: ``Xc = -left``, ``Yc = ahead
    sin(tilt) - up cos(tilt)``, ``Zc = ahead cos(tilt) + up sin(tilt)``; this
    is the transpose of that map.
    """
    ca, sa = geom.cos_tilt, geom.sin_tilt
    optical_from_body = np.array([[0.0, -1.0, 0.0], [sa, 0.0, -ca], [ca, 0.0, sa]])
    return optical_from_body.T


@cache
def _geometry(settings: Settings) -> CameraGeometry:
    return CameraGeometry.from_settings(settings)


@cache
def _camera_rotation(settings: Settings) -> dict[str, float]:
    return _quaternion(camera_in_body(_geometry(settings)))


def calibration(settings: Settings, t_ns: int) -> Message:
    """foxglove.CameraCalibration of the learner's camera (pinhole, no distortion)."""
    g = _geometry(settings)
    cx, cy = g.cx - 0.5, g.cy - 0.5
    return {
        "timestamp": stamp(t_ns),
        "frame_id": CAMERA,
        "width": int(g.width),
        "height": int(g.height),
        "distortion_model": "plumb_bob",
        "D": [0.0, 0.0, 0.0, 0.0, 0.0],
        "K": [g.fx, 0.0, cx, 0.0, g.fy, cy, 0.0, 0.0, 1.0],
        "R": [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        "P": [g.fx, 0.0, cx, 0.0, 0.0, g.fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
    }


def transforms(snap: Snapshot, settings: Settings, t_ns: int) -> Message:
    """foxglove.FrameTransforms of one step (``/tf``).

    ``world`` -> ``learner``, ``world`` -> ``agent`` (with an opponent) and
    ``world`` -> ``ball`` (at the ball's centre): everything that moves moves
    through ``/tf``, so that :func:`scene` is constant.  The camera's mount on
    the learner does not move: :func:`camera_mount` (``/tf_static``).
    """
    x, y, th = snap.learner
    agent = None
    if snap.agent is not None:
        ax, ay, ath = snap.agent
        agent = (ax, ay, math.sin(ath / 2), math.cos(ath / 2))
    return yaw_transforms(
        stamp(t_ns), (x, y, math.sin(th / 2), math.cos(th / 2)), agent, snap.ball, settings
    )


def yaw_transforms(
    ts: dict[str, int],
    learner: tuple[float, float, float, float],
    agent: tuple[float, float, float, float] | None,
    ball: tuple[float, float],
    settings: Settings,
) -> Message:
    """:func:`transforms` from each robot's (x, y, qz, qw), the yaw quaternion's z and w."""

    def tf(
        parent: str, child: str, xyz: tuple[float, float, float], rotation: dict[str, float]
    ) -> Message:
        return {
            "timestamp": ts,
            "parent_frame_id": parent,
            "child_frame_id": child,
            "translation": {"x": xyz[0], "y": xyz[1], "z": xyz[2]},
            "rotation": rotation,
        }

    def yaw(qz: float, qw: float) -> dict[str, float]:
        return {"x": 0.0, "y": 0.0, "z": qz, "w": qw}

    out = [tf(WORLD, LEARNER, (learner[0], learner[1], 0.0), yaw(*learner[2:]))]
    if agent is not None:
        out.append(tf(WORLD, AGENT, (agent[0], agent[1], 0.0), yaw(*agent[2:])))
    out.append(tf(WORLD, BALL, (ball[0], ball[1], settings.ball.radius), yaw(0.0, 1.0)))
    return {"transforms": out}


def camera_mount(settings: Settings, t_ns: int) -> Message:
    """foxglove.FrameTransforms ``learner`` -> ``learner_camera`` (``/tf_static``).

    Written at each episode's first step: Foxglove keeps a frame's newest
    transform for every later time, as ROS viewers do with ``/tf_static``.
    """
    return {
        "transforms": [
            {
                "timestamp": stamp(t_ns),
                "parent_frame_id": LEARNER,
                "child_frame_id": CAMERA,
                "translation": {"x": 0.0, "y": 0.0, "z": _geometry(settings).cam_z},
                "rotation": _camera_rotation(settings),
            }
        ]
    }


def _pose(x: float, y: float, z: float, rotation: dict[str, float] | None = None) -> dict[str, Any]:
    return {
        "position": {"x": x, "y": y, "z": z},
        "orientation": rotation or {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
    }


def _cube(
    x: float,
    y: float,
    z: float,
    size: tuple[float, float, float],
    rgb: tuple[float, float, float],
    a: float = 1.0,
) -> dict[str, Any]:
    return {
        "pose": _pose(x, y, z),
        "size": {"x": size[0], "y": size[1], "z": size[2]},
        "color": rgba(rgb, a),
    }


def _entity(t_ns: int, frame: str, eid: str, locked: bool, **primitives: list[Any]) -> Message:
    entity: Message = {
        "timestamp": stamp(t_ns),
        "frame_id": frame,
        "id": eid,
        "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": locked,
        "metadata": [],
    }
    for kind in (
        "arrows",
        "cubes",
        "spheres",
        "cylinders",
        "lines",
        "triangles",
        "texts",
        "models",
    ):
        entity[kind] = primitives.get(kind, [])
    return entity


def scene(
    settings: Settings,
    t_ns: int,
    *,
    agent: bool = True,
    wall_height: float = WALL_HEIGHT,
    line_width: float = LINE_WIDTH,
    marker_radius: float = MARKER_RADIUS,
) -> Message:
    """foxglove.SceneUpdate with the whole world, in the renderer's colours and sizes.

    Entities: ``field`` (floor, walls, goal, line; in ``world``), and, each
    frame-locked to its frame of :func:`transforms`, ``ball`` (a sphere),
    ``learner`` and ``agent`` (body box, heading arrow and, for the opponent, its
    markers).  The message is the same at every step (motion is in ``/tf``):
    write it at each episode's first step.  Foxglove keeps entities of lifetime
    zero until replaced, and after a seek it re-reads each topic's latest
    message before the new time, so that one message suffices.
    """
    r, b = settings.robot, settings.ball
    d = 2 * b.radius
    entities = [
        _entity(t_ns, WORLD, "field", False, cubes=_field(settings.field, wall_height, line_width)),
        _entity(
            t_ns,
            BALL,
            "ball",
            True,
            spheres=[
                {
                    "pose": _pose(0.0, 0.0, 0.0),
                    "size": {"x": d, "y": d, "z": d},
                    "color": rgba(_rgb("ball")),
                }
            ],
        ),
        _robot(t_ns, LEARNER, r.length, r.width, r.height, _rgb("learner"), []),
    ]
    if agent:
        mz = r.height + MARKER_LIFT
        m = 2 * marker_radius
        markers = [
            {
                "pose": _pose(sign * r.marker_offset, 0.0, mz),
                "size": {"x": m, "y": m, "z": m},
                "color": rgba(_rgb("marker")),
            }
            for sign in (1.0, -1.0)
        ]
        entities.append(_robot(t_ns, AGENT, r.length, r.width, r.height, _rgb("agent"), markers))
    return {"deletions": [], "entities": entities}


@cache
def _field(f: FieldSettings, wall_height: float, line_width: float) -> list[dict[str, Any]]:
    """The field's cubes: floor, walls (open at the goal's mouth), goal, line."""
    hx, hy, wt = f.length / 2, f.width / 2, 0.05
    wh = wall_height
    side = hy - f.goal_width / 2  # the goal wall beside the mouth, each side
    wall = _rgb("wall")
    return [
        _cube(0.0, 0.0, -0.005, (f.length, f.width, 0.01), _rgb("field")),
        _cube(0.0, hy + wt / 2, wh / 2, (f.length + 2 * wt, wt, wh), wall),
        _cube(0.0, -hy - wt / 2, wh / 2, (f.length + 2 * wt, wt, wh), wall),
        _cube(-hx - wt / 2, 0.0, wh / 2, (wt, f.width, wh), wall),
        _cube(hx + wt / 2, hy - side / 2, wh / 2, (wt, side, wh), wall),
        _cube(hx + wt / 2, -hy + side / 2, wh / 2, (wt, side, wh), wall),
        _cube(
            hx + wt / 2,
            0.0,
            f.goal_height / 2,
            (wt, f.goal_width, f.goal_height),
            _rgb("goal"),
            0.8,
        ),
        _cube(hx - f.line_distance, 0.0, 0.001, (line_width, f.line_length, 0.002), _rgb("line")),
    ]


def _robot(
    t_ns: int,
    frame: str,
    length: float,
    width: float,
    height: float,
    rgb: tuple[float, float, float],
    markers: list[Any],
) -> Message:
    arrow = {
        "pose": _pose(0.0, 0.0, height + 0.01),
        "shaft_length": 0.6 * length,
        "shaft_diameter": 0.02,
        "head_length": 0.06,
        "head_diameter": 0.05,
        "color": rgba((1.0, 1.0, 1.0)),
    }
    return _entity(
        t_ns,
        frame,
        frame,
        True,
        cubes=[_cube(0.0, 0.0, height / 2, (length, width, height), rgb)],
        arrows=[arrow],
        spheres=markers,
    )

"""Foxglove messages of one simulator step, as JSON-able dicts (no I/O here).

Each builder returns a message of one of Foxglove's own schemas (the npm
package ``@foxglove/schemas``, version :data:`SCHEMAS_VERSION`, whose JSON
Schemas ship in ``foxglove_schemas/`` under its MIT licence); an MCAP writer
puts each on its channel with schema encoding ``jsonschema``, message encoding
``json`` and the schema name of :data:`TOPICS`.

Topics and frames
-----------------
========================  ===========================  ===================================
topic                     schema                       content
========================  ===========================  ===================================
``/camera/calibration``   foxglove.CameraCalibration   the learner's camera (:func:`calibration`)
``/camera/annotations``   foxglove.ImageAnnotations    each agent's feature points and outline
``/camera/image``         foxglove.CompressedImage     the rendered camera view, PNG (or RawImage)
``/top/image``            foxglove.CompressedImage     the rendered top view, PNG
``/scene``                foxglove.SceneUpdate         field, walls, goal, line, ball, robots
``/tf``                   foxglove.FrameTransforms     the frames below, as they move
========================  ===========================  ===================================

The poses are the ``/tf`` frames; a log's ``/truth/<object>`` topics are its
contract's (the ``truth.*`` numbers, schema ``cvatool.Truth.<object>``, written
by the MCAP writer), which a Plot panel graphs (``/truth/ball.vx``).

Frames: ``world`` (the field's frame of :mod:`cvatool.sim.settings`: origin at
the centre, x towards the goal, z up), ``learner`` and ``agent`` (each robot's
body: x ahead, y left, z up, on the floor below its centre), ``ball`` (at its
centre, axes as ``world``'s) and ``learner_camera`` (the optical frame Foxglove
expects: z along the optical axis, x right, y down in the image); ``/tf`` holds
world -> learner -> learner_camera, world -> agent and world -> ball.  The
calibration's ``K`` follows ROS's and OpenCV's convention (integer coordinates
at pixel centres), so its principal point is the camera model's ``(W/2, H/2)``
minus half a pixel; annotations use Foxglove's convention (origin at the image's
top-left corner), the camera model's, so a feature's pixel coordinates are used
as they are.

Every message of one step carries the step's timestamp; Foxglove's Image panel
matches annotations to images by it.  Motion goes through ``/tf`` only, so the
calibration and the scene are constant: :func:`episode_messages` are written at
each episode's first step, :func:`step_messages` at every step.  Messages may
share their constant parts (the field's cubes): treat them as read-only.
"""

from __future__ import annotations

import base64
import json
import math
from collections.abc import Mapping
from functools import cache
from importlib import resources
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._png import png as png
from ._png import png_indexed as png_indexed
from .camera import MARKER_LIFT, CameraGeometry
from .render import COLOURS, LINE_WIDTH, MARKER_RADIUS, WALL_HEIGHT, Snapshot
from .settings import FieldSettings, Settings

Message = dict[str, Any]

SCHEMAS_VERSION = "2.1.0"
"""The ``@foxglove/schemas`` release the shipped JSON Schemas come from."""
TOPICS: dict[str, str] = {
    "/camera/calibration": "foxglove.CameraCalibration",
    "/camera/annotations": "foxglove.ImageAnnotations",
    "/camera/image": "foxglove.CompressedImage",
    "/scene": "foxglove.SceneUpdate",
    "/tf": "foxglove.FrameTransforms",
    "/top/image": "foxglove.CompressedImage",
}
"""Schema name of each topic (``/camera/image`` is foxglove.RawImage with ``png=False``)."""
WORLD, LEARNER, AGENT, BALL, CAMERA = "world", "learner", "agent", "ball", "learner_camera"
"""Frame ids."""
TOP_VIEW = "top_view"
"""Frame id of the top view's image (a picture of ``world`` from above, not a camera)."""

ANNOTATION_COLOURS: dict[str, tuple[float, float, float]] = {
    "ball": (1.0, 0.55, 0.0),
    "goal": (0.0, 0.9, 1.0),
    "line": (1.0, 0.2, 1.0),
    "agent": (0.3, 1.0, 0.2),
}
"""Annotation colour of each simulator agent (others cycle through :data:`EXTRA_COLOURS`)."""
EXTRA_COLOURS: tuple[tuple[float, float, float], ...] = (
    (1.0, 1.0, 0.3), (0.6, 0.6, 1.0), (1.0, 0.5, 0.5), (0.5, 1.0, 0.8))


@cache
def schema(name: str) -> dict[str, Any]:
    """The JSON Schema of a Foxglove schema name (``"foxglove.SceneUpdate"``).

    Raises
    ------
    KeyError
        For a schema that is not shipped.
    """
    return json.loads(schema_bytes(name))  # type: ignore[no-any-return]


@cache
def schema_bytes(name: str) -> bytes:
    """The shipped JSON Schema file of ``name``, as bytes (an MCAP Schema record's data)."""
    folder = resources.files("cvatool.sim") / "foxglove_schemas"
    path = folder / f"{name}.json"
    if not path.is_file():
        shipped = sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".json"))
        raise KeyError(f"no shipped Foxglove schema {name!r}; shipped: {', '.join(shipped)}")
    return path.read_bytes()


def stamp(t_ns: int) -> dict[str, int]:
    """Foxglove's ``time`` of a timestamp in nanoseconds (>= 0)."""
    if t_ns < 0:
        raise ValueError(f"a Foxglove timestamp cannot be negative, got {t_ns} ns")
    sec, nsec = divmod(int(t_ns), 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def _colour(rgb: tuple[float, float, float], a: float = 1.0) -> dict[str, float]:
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
    """foxglove.FrameTransforms of one step.

    ``world`` -> ``learner`` -> ``learner_camera``, ``world`` -> ``agent`` (with
    an opponent) and ``world`` -> ``ball`` (at the ball's centre): everything that
    moves moves through ``/tf``, so that :func:`scene` is constant.
    """
    x, y, th = snap.learner
    agent = None
    if snap.agent is not None:
        ax, ay, ath = snap.agent
        agent = (ax, ay, math.sin(ath / 2), math.cos(ath / 2))
    return _transforms(stamp(t_ns), (x, y, math.sin(th / 2), math.cos(th / 2)), agent,
                       snap.ball, settings)


def _transforms(ts: dict[str, int], learner: tuple[float, float, float, float],
                agent: tuple[float, float, float, float] | None, ball: tuple[float, float],
                settings: Settings) -> Message:
    """:func:`transforms` from each robot's (x, y, qz, qw), the yaw quaternion's z and w."""

    def tf(parent: str, child: str, xyz: tuple[float, float, float],
           rotation: dict[str, float]) -> Message:
        return {"timestamp": ts, "parent_frame_id": parent, "child_frame_id": child,
                "translation": {"x": xyz[0], "y": xyz[1], "z": xyz[2]}, "rotation": rotation}

    def yaw(qz: float, qw: float) -> dict[str, float]:
        return {"x": 0.0, "y": 0.0, "z": qz, "w": qw}

    out = [tf(WORLD, LEARNER, (learner[0], learner[1], 0.0), yaw(*learner[2:])),
           tf(LEARNER, CAMERA, (0.0, 0.0, _geometry(settings).cam_z),
              _camera_rotation(settings))]
    if agent is not None:
        out.append(tf(WORLD, AGENT, (agent[0], agent[1], 0.0), yaw(*agent[2:])))
    out.append(tf(WORLD, BALL, (ball[0], ball[1], settings.ball.radius), yaw(0.0, 1.0)))
    return {"transforms": out}


def _pose(x: float, y: float, z: float, rotation: dict[str, float] | None = None
          ) -> dict[str, Any]:
    return {"position": {"x": x, "y": y, "z": z},
            "orientation": rotation or {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}


def _cube(x: float, y: float, z: float, size: tuple[float, float, float],
          rgb: tuple[float, float, float], a: float = 1.0) -> dict[str, Any]:
    return {"pose": _pose(x, y, z), "size": {"x": size[0], "y": size[1], "z": size[2]},
            "color": _colour(rgb, a)}


def _entity(t_ns: int, frame: str, eid: str, locked: bool, **primitives: list[Any]
            ) -> Message:
    entity: Message = {"timestamp": stamp(t_ns), "frame_id": frame, "id": eid,
                       "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": locked,
                       "metadata": []}
    for kind in ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts",
                 "models"):
        entity[kind] = primitives.get(kind, [])
    return entity


def scene(settings: Settings, t_ns: int, *, agent: bool = True,
          wall_height: float = WALL_HEIGHT, line_width: float = LINE_WIDTH,
          marker_radius: float = MARKER_RADIUS) -> Message:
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
        _entity(t_ns, WORLD, "field", False, cubes=_field(settings.field, wall_height,
                                                           line_width)),
        _entity(t_ns, BALL, "ball", True, spheres=[
            {"pose": _pose(0.0, 0.0, 0.0), "size": {"x": d, "y": d, "z": d},
             "color": _colour(_rgb("ball"))}]),
        _robot(t_ns, LEARNER, r.length, r.width, r.height, _rgb("learner"), []),
    ]
    if agent:
        mz = r.height + MARKER_LIFT
        m = 2 * marker_radius
        markers = [{"pose": _pose(sign * r.marker_offset, 0.0, mz),
                    "size": {"x": m, "y": m, "z": m}, "color": _colour(_rgb("marker"))}
                   for sign in (1.0, -1.0)]
        entities.append(_robot(t_ns, AGENT, r.length, r.width, r.height, _rgb("agent"),
                               markers))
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
        _cube(hx + wt / 2, 0.0, f.goal_height / 2, (wt, f.goal_width, f.goal_height),
              _rgb("goal"), 0.8),
        _cube(hx - f.line_distance, 0.0, 0.001, (line_width, f.line_length, 0.002),
              _rgb("line")),
    ]


def _robot(t_ns: int, frame: str, length: float, width: float, height: float,
           rgb: tuple[float, float, float], markers: list[Any]) -> Message:
    arrow = {"pose": _pose(0.0, 0.0, height + 0.01), "shaft_length": 0.6 * length,
             "shaft_diameter": 0.02, "head_length": 0.06, "head_diameter": 0.05,
             "color": _colour((1.0, 1.0, 1.0))}
    return _entity(t_ns, frame, frame, True, cubes=[
        _cube(0.0, 0.0, height / 2, (length, width, height), rgb)], arrows=[arrow],
        spheres=markers)


def image_annotations(features: Mapping[str, float], t_ns: int) -> Message:
    """foxglove.ImageAnnotations of one step's observed features.

    Parameters
    ----------
    features : mapping of str to float
        Contract columns ``y.<agent>.<name>`` (pixels, camera-model convention);
        NaN or None = not observed, and nothing is drawn for it.
    t_ns : int

    Returns
    -------
    dict
        Per agent, in its colour: its feature points, its outline (the goal's
        four corners as a closed loop, the line's two ends and the opponent's
        two markers as a segment; a ring around a lone point such as the ball's
        centre) and its name at the first point.  The simulator's agents
        use the sim's feature names; any other agent's features pair up as
        ``<p>x``/``<p>y`` or ``x<p>``/``y<p>``.
    """
    ts = stamp(t_ns)
    by_agent: dict[str, dict[str, float]] = {}
    for col, value in features.items():
        parts = col.split(".")
        if len(parts) != 3 or parts[0] != "y" or value is None:
            continue
        v = float(value)
        if math.isfinite(v):
            by_agent.setdefault(parts[1], {})[parts[2]] = v
    points: list[Message] = []
    circles: list[Message] = []
    texts: list[Message] = []
    extra = 0
    for agent, feats in by_agent.items():
        if agent in ANNOTATION_COLOURS:
            rgb = ANNOTATION_COLOURS[agent]
        else:
            rgb = EXTRA_COLOURS[extra % len(EXTRA_COLOURS)]
            extra += 1
        pts, outline, loop = _shape(agent, feats)
        if not pts:
            continue
        colour = _colour(rgb)
        clear = _colour(rgb, 0.0)
        points.append({"timestamp": ts, "type": 1, "points": [{"x": x, "y": y} for x, y in pts],
                       "outline_color": colour, "outline_colors": [], "fill_color": colour,
                       "thickness": 5.0})
        if len(outline) >= 2:
            points.append({"timestamp": ts, "type": 2 if loop else 3,
                           "points": [{"x": x, "y": y} for x, y in outline],
                           "outline_color": colour, "outline_colors": [], "fill_color": clear,
                           "thickness": 2.0})
        elif len(pts) == 1:
            circles.append({"timestamp": ts, "position": {"x": pts[0][0], "y": pts[0][1]},
                            "diameter": 14.0, "thickness": 2.0, "fill_color": clear,
                            "outline_color": colour})
        texts.append({"timestamp": ts, "position": {"x": pts[0][0], "y": pts[0][1]},
                      "text": agent, "font_size": 10.0, "text_color": colour,
                      "background_color": _colour((0.0, 0.0, 0.0), 0.5)})
    return {"timestamp": ts, "circles": circles, "points": points, "texts": texts}


def _shape(agent: str, f: dict[str, float]
           ) -> tuple[list[tuple[float, float]], list[tuple[float, float]], bool]:
    """(feature points, outline points, outline closed) of one agent's observed features."""

    def pick(*pairs: tuple[str, str]) -> list[tuple[float, float]]:
        return [(f[a], f[b]) for a, b in pairs if a in f and b in f]

    if agent == "goal" and set(f) >= {"xl", "xr", "yul", "yur", "ybl", "ybr"}:
        corners = pick(("xl", "yul"), ("xr", "yur"), ("xr", "ybr"), ("xl", "ybl"))
        return corners, corners, True
    if agent == "line":
        ends = pick(("xl", "yl"), ("xr", "yr"))
        return ends, ends if len(ends) == 2 else [], False
    if agent == "agent":
        marks = pick(("m1x", "m1y"), ("m2x", "m2y"))
        return marks, marks if len(marks) == 2 else [], False
    if agent == "ball":
        return pick(("xc", "yc")), [], False
    pairs = []
    for name in sorted(f):
        if name.endswith("x") and name[:-1] + "y" in f:
            pairs.append((name, name[:-1] + "y"))
        elif name.startswith("x") and "y" + name[1:] in f:
            pairs.append((name, "y" + name[1:]))
    pts = pick(*pairs)
    return pts, [], False


def image(rgb: NDArray[np.uint8], t_ns: int, *, compressed: bool = True,
          frame_id: str = CAMERA) -> Message:
    """An image: foxglove.CompressedImage (PNG) or, with ``compressed=False``, RawImage.

    Bytes are base64 text, as Foxglove's JSON encoding of ``bytes`` fields expects.
    """
    if compressed:
        return compressed_image(png(rgb), t_ns, frame_id)
    h, w = rgb.shape[:2]
    return {"timestamp": stamp(t_ns), "frame_id": frame_id, "width": int(w), "height": int(h),
            "encoding": "rgb8", "step": int(3 * w),
            "data": base64.b64encode(np.ascontiguousarray(rgb).tobytes()).decode("ascii")}


def compressed_image(data: bytes, t_ns: int, frame_id: str = CAMERA,
                     image_format: str = "png") -> Message:
    """foxglove.CompressedImage of an encoded picture (``data``, e.g. :func:`png_indexed`'s)."""
    return {"timestamp": stamp(t_ns), "frame_id": frame_id,
            "data": base64.b64encode(data).decode("ascii"), "format": image_format}


def episode_messages(settings: Settings, t_ns: int, agent: bool = True) -> dict[str, Message]:
    """The constant topics, for each episode's first step: calibration and scene."""
    return {"/camera/calibration": calibration(settings, t_ns),
            "/scene": scene(settings, t_ns, agent=agent)}


def step_messages(snap: Snapshot, features: Mapping[str, float], t_ns: int, settings: Settings,
                  rgb: NDArray[np.uint8] | None = None) -> dict[str, Message]:
    """The topics that change at every step (``/camera/image`` only when ``rgb`` is given).

    Returns
    -------
    dict of topic to message
        ``/tf``, ``/camera/annotations`` and maybe ``/camera/image``.
    """
    out: dict[str, Message] = {
        "/camera/annotations": image_annotations(features, t_ns),
        "/tf": transforms(snap, settings, t_ns),
    }
    if rgb is not None:
        out["/camera/image"] = image(rgb, t_ns)
    return out

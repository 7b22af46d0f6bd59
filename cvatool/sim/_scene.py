"""What :mod:`cvatool.sim.render` draws with: labels, colours, sizes and poses.

The labels a camera pixel can show and their colours (the paper's: ball red,
goal blue, opponent yellow), the sizes the physics does not have (wall height,
line width, marker radius), and the maths that places robots and the camera:
:func:`camera_rotation`, a camera pose's world-to-camera map and a robot's
body frame.  Re-exported by :mod:`cvatool.sim.render`, where they are public.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from ._raster import Point
from .camera import CameraGeometry

FloatArray = NDArray[np.float64]
Image = NDArray[np.uint8]

LABELS: tuple[str, ...] = (
    "background",
    "wall",
    "field",
    "goal",
    "line",
    "ball",
    "agent",
    "agent_top",
    "agent_front",
    "marker",
)
"""What a camera pixel shows (:meth:`.Renderer.camera_labels`), by label index."""
BACKGROUND, WALL, FIELD, GOAL, LINE, BALL, AGENT, AGENT_TOP, AGENT_FRONT, MARKER = range(10)

COLOURS: dict[str, tuple[int, int, int]] = {
    "background": (92, 96, 110),
    "wall": (232, 232, 228),
    "field": (46, 139, 67),
    "goal": (30, 70, 225),
    "line": (255, 255, 255),
    "ball": (225, 30, 25),
    "agent": (235, 200, 20),
    "agent_top": (252, 228, 90),
    "agent_front": (190, 150, 10),
    "marker": (20, 20, 20),
    "learner": (70, 175, 240),
    "learner_front": (25, 95, 160),
    "fov": (255, 255, 255),
}
"""RGB colours, by label name (plus the top view's learner and field of view)."""
PALETTE: Image = np.array([COLOURS[name] for name in LABELS], dtype=np.uint8)
"""RGB of each camera label, row = label index."""

WALL_HEIGHT = 0.2
"""Height of the walls in the pictures (m); the physics has no wall height."""
LINE_WIDTH = 0.05
"""Width of the painted white line (m); its features are the ends of its centre line."""
MARKER_RADIUS = 0.02
"""Radius of the opponent's marker spheres in the pictures (m)."""
NEAR = 1e-3
"""Near clipping depth (m)."""
TRAIL_SECONDS = 3.0  # the top view shows the ball's positions over this many seconds


def camera_rotation(geom: CameraGeometry, heading: float) -> FloatArray:
    """The rotation ``R`` with ``(Xc, Yc, Zc) = R (p - camera)`` for a robot's heading.

    The rows are :func:`cvatool.sim.camera.project`'s formulas: ``Xc = -left``,
    ``Yc = ahead sin(tilt) - up cos(tilt)``, ``Zc = ahead cos(tilt) + up sin(tilt)``.
    """
    c, s = math.cos(heading), math.sin(heading)
    ca, sa = geom.cos_tilt, geom.sin_tilt
    return np.array([[s, -c, 0.0], [sa * c, sa * s, -ca], [ca * c, ca * s, sa]])


class Pose:
    """One camera's world-to-camera transform, in plain Python (a few points per call)."""

    __slots__ = ("c", "ca", "s", "sa", "x", "y", "z")

    def __init__(self, geom: CameraGeometry, x: float, y: float, heading: float) -> None:
        self.x, self.y, self.z = x, y, geom.cam_z
        self.c, self.s = math.cos(heading), math.sin(heading)
        self.ca, self.sa = geom.cos_tilt, geom.sin_tilt

    def to_camera(self, p: Point) -> Point:
        """:func:`camera_rotation` applied to ``p - camera``."""
        dx, dy, dz = p[0] - self.x, p[1] - self.y, p[2] - self.z
        a = self.c * dx + self.s * dy
        return (self.s * dx - self.c * dy, self.sa * a - self.ca * dz, self.ca * a + self.sa * dz)


def on_body(pose: tuple[float, float, float], pts: Sequence[Point]) -> list[Point]:
    """Points given in a robot's frame (ahead, left, up), in world coordinates."""
    x, y, th = pose
    c, s = math.cos(th), math.sin(th)
    return [(x + c * a - s * b, y + s * a + c * b, z) for a, b, z in pts]

"""Pictures of the soccer world: the learner's camera view and a top view, in numpy.

Camera view
-----------
:meth:`Renderer.camera` draws what the learner's camera sees, at the camera's
resolution (256 x 240 by default), with the projection of
:mod:`cvatool.sim.camera` (the one that makes the features): the green field,
the walls (``wall_height``, white) with the room above them, the white line
(``line_width`` wide, centred on the segment whose ends are the line's
features), the blue goal (the rectangle of its four feature corners), the red
ball (a sphere of ``ball.radius``), and the opponent, a yellow box of the
robot's size (top face lighter, front face darker) with its two markers
(black spheres of ``marker_radius`` centred on the marker points).  Colours are
the paper's (ball red, goal blue, opponent yellow).  Pixels follow the camera
model's convention (origin at the top-left corner of the image, pixel ``(r, c)``
covers ``[c, c+1] x [r, r+1]`` and shows what its centre sees), so a feature at
``(x, y)`` lies in pixel ``(floor(y), floor(x))``.

As in the camera model, the learner does not see its own body.  Everything
flat (field, walls, goal, line, the faces of the opponent's box that face the
camera) is a convex polygon projected and clipped at the near plane; the ball
and the markers are ray-cast, exactly, in their bounding boxes.  The painter's
order is exact: the room, the walls, the field, the goal and the line can hide
nothing; the ball and the opponent are disjoint convex bodies, and the one on
the camera's side of the plane separating them is drawn last, so that a ball
partly behind the opponent is drawn partly.  The goal is drawn as a panel in
its mouth, in front of a ball that rolled into it (the camera model does not let
the goal hide the ball either).

Top view
--------
:meth:`Renderer.top` draws the field from above (``x`` to the right, towards
the goal; ``y`` up): walls, goal, line, the learner (light blue) and the
opponent (yellow, markers black) with their headings, the ball, the ball's
recent trail, and the learner's field of view (the floor the camera sees,
lightened, clipped to the field).

Examples
--------
>>> r = Renderer()
>>> snap = Snapshot(learner=(0.0, 0.0, 0.0), ball=(1.0, 0.0), agent=(1.2, 0.6, 3.0))
>>> r.camera(snap).shape, r.top(snap).shape
((240, 256, 3), (300, 440, 3))
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ._raster import Point, clip_plane, fill_polygon
from ._scene import AGENT as AGENT
from ._scene import AGENT_FRONT as AGENT_FRONT
from ._scene import AGENT_TOP as AGENT_TOP
from ._scene import BACKGROUND as BACKGROUND
from ._scene import BALL as BALL
from ._scene import COLOURS as COLOURS
from ._scene import FIELD as FIELD
from ._scene import GOAL as GOAL
from ._scene import LABELS as LABELS
from ._scene import LINE as LINE
from ._scene import LINE_WIDTH as LINE_WIDTH
from ._scene import MARKER as MARKER
from ._scene import MARKER_RADIUS as MARKER_RADIUS
from ._scene import NEAR as NEAR
from ._scene import PALETTE as PALETTE
from ._scene import TRAIL_SECONDS as TRAIL_SECONDS
from ._scene import WALL as WALL
from ._scene import WALL_HEIGHT as WALL_HEIGHT
from ._scene import FloatArray, Image, Pose, on_body
from ._scene import camera_rotation as camera_rotation
from ._topview import TopView
from .camera import MARKER_LIFT, CameraGeometry
from .settings import Settings
from .world import World

_RGB = np.dtype("V3")
_PALETTE_V3 = np.frombuffer(PALETTE.tobytes(), dtype=_RGB)


@dataclass(frozen=True)
class Snapshot:
    """Where everything is at one instant, in world units (m, rad).

    Attributes
    ----------
    learner : (x, y, theta)
    ball : (x, y)
    agent : (x, y, theta) or None
        The opponent, when there is one.
    """

    learner: tuple[float, float, float]
    ball: tuple[float, float]
    agent: tuple[float, float, float] | None = None

    @classmethod
    def from_world(cls, world: World, env: int = 0) -> Snapshot:
        """The state of environment ``env`` of a :class:`~cvatool.sim.world.World`."""
        learner = (float(world.rx[env, 0]), float(world.ry[env, 0]), float(world.th[env, 0]))
        agent = None
        if world.n_robots == 2:
            agent = (float(world.rx[env, 1]), float(world.ry[env, 1]), float(world.th[env, 1]))
        return cls(learner, (float(world.bx[env]), float(world.by[env])), agent)

    @classmethod
    def from_truth(cls, row: Mapping[str, float]) -> Snapshot:
        """Read a log row's ``truth.*`` columns (the contract's names; no agent when absent).

        Raises
        ------
        KeyError
            When a learner or ball column is missing.
        """
        learner = tuple(float(row[f"truth.learner.{k}"]) for k in ("x", "y", "theta"))
        ball = (float(row["truth.ball.x"]), float(row["truth.ball.y"]))
        agent = None
        if "truth.agent.x" in row and not math.isnan(float(row["truth.agent.x"])):
            agent = tuple(float(row[f"truth.agent.{k}"]) for k in ("x", "y", "theta"))
        return cls(learner, ball, agent)  # type: ignore[arg-type]


class Renderer:
    """Draws :class:`Snapshot` s of one world's settings.

    Parameters
    ----------
    settings : Settings, optional
    wall_height, line_width, marker_radius : float
        Sizes the physics does not have (m).
    top_scale : float
        Top view: pixels per metre.
    top_margin : float
        Top view: the margin drawn around the walls (m).
    """

    def __init__(
        self,
        settings: Settings | None = None,
        *,
        wall_height: float = WALL_HEIGHT,
        line_width: float = LINE_WIDTH,
        marker_radius: float = MARKER_RADIUS,
        top_scale: float = 100.0,
        top_margin: float = 0.2,
    ) -> None:
        s = settings if settings is not None else Settings()
        self.settings = s
        g = self.geom = CameraGeometry.from_settings(s)
        self.width, self.height = int(g.width), int(g.height)
        self.marker_radius = marker_radius
        f = s.field
        hx, hy = f.length / 2, f.width / 2
        lx, hl = hx - f.line_distance, f.line_length / 2
        gw, lw, gh = f.goal_width / 2, line_width / 2, f.goal_height
        wh = wall_height
        above = g.cam_z > wall_height
        # the static scene: convex polygons in the order they are painted; seen from above
        # the rim of the walls, rays through it meet a wall or the field, others the room
        self._base = BACKGROUND if above else WALL
        self._static: list[tuple[int, list[Point]]] = [
            (
                WALL if above else BACKGROUND,
                [(hx, hy, wh), (-hx, hy, wh), (-hx, -hy, wh), (hx, -hy, wh)],
            ),
            (FIELD, [(hx, hy, 0.0), (-hx, hy, 0.0), (-hx, -hy, 0.0), (hx, -hy, 0.0)]),
            (GOAL, [(hx, gw, 0.0), (hx, gw, gh), (hx, -gw, gh), (hx, -gw, 0.0)]),
            (
                LINE,
                [(lx + lw, hl, 0.0), (lx - lw, hl, 0.0), (lx - lw, -hl, 0.0), (lx + lw, -hl, 0.0)],
            ),
        ]
        self._line_ends = ((lx, hl, 0.0), (lx, -hl, 0.0))
        self._cols = np.arange(self.width + 1, dtype=np.int16)
        # camera rays through the pixel centres: d = (dxn, dyn, 1) in camera coordinates
        self._dxn = (np.arange(self.width) + 0.5 - g.cx) / g.fx
        self._dyn = (np.arange(self.height) + 0.5 - g.cy) / g.fy
        self._dd = self._dxn[None, :] ** 2 + self._dyn[:, None] ** 2 + 1.0
        self._lab = np.empty((self.height, self.width), dtype=np.uint8)
        self._top = TopView(self, top_scale, top_margin, lw)

    # -- camera view ---------------------------------------------------------------------

    def camera(self, snap: Snapshot, out: Image | None = None) -> Image:
        """The learner's camera image, shape ``(height_px, width_px, 3)``, RGB uint8."""
        lab = self.camera_labels(snap)
        if out is None:
            out = np.empty((self.height, self.width, 3), dtype=np.uint8)
        if out.flags.c_contiguous and out.shape == (self.height, self.width, 3):
            # one 3-byte item per pixel: twice as fast as taking (H, W, 3) uint8 rows
            np.take(_PALETTE_V3, lab, out=out.view(_RGB).reshape(lab.shape), mode="clip")
        else:
            np.take(PALETTE, lab, axis=0, out=out)
        return out

    def camera_labels(self, snap: Snapshot) -> NDArray[np.uint8]:
        """What each pixel of the learner's camera shows, as :data:`LABELS` indices.

        The array is reused by the next call; copy it to keep it.
        """
        cam = Pose(self.geom, *snap.learner)
        lab = self._lab
        lab.fill(self._base)
        for label, poly in self._static:
            self._polygon(lab, poly, cam, label)
        self._segment(lab, self._line_ends, cam, LINE)
        radius = self.settings.ball.radius
        ball = (snap.ball[0], snap.ball[1], radius)
        if snap.agent is None:
            self._sphere(lab, ball, radius, cam, BALL)
            return lab
        # painter's order: the ball and the opponent are disjoint convex bodies, so the plane
        # through the body's point nearest the ball's centre separates them, and the one on
        # the camera's side of it is never hidden by the other
        in_front = self._ball_in_front(ball, snap.agent, cam)
        if not in_front:
            self._sphere(lab, ball, radius, cam, BALL)
        self._robot(lab, snap.agent, cam)
        if in_front:
            self._sphere(lab, ball, radius, cam, BALL)
        return lab

    def _ball_in_front(self, ball: Point, pose: tuple[float, float, float], cam: Pose) -> bool:
        g = self.geom
        ox, oy, oth = pose
        c, s = math.cos(oth), math.sin(oth)
        top = g.body_height + MARKER_LIFT + self.marker_radius  # the markers stick out on top

        def local(p: Point) -> Point:
            dx, dy = p[0] - ox, p[1] - oy
            return (c * dx + s * dy, c * dy - s * dx, p[2])

        q = local(ball)
        bounds = ((-g.half_length, g.half_length), (-g.half_width, g.half_width), (0.0, top))
        near = tuple(min(max(v, lo), hi) for v, (lo, hi) in zip(q, bounds, strict=True))
        normal = [q[k] - near[k] for k in range(3)]
        eye = local((cam.x, cam.y, cam.z))
        return sum((eye[k] - near[k]) * normal[k] for k in range(3)) >= 0

    def _robot(self, lab: NDArray[np.uint8], pose: tuple[float, float, float], cam: Pose) -> None:
        """The opponent: the faces of its box that face the camera, then its markers."""
        g = self.geom
        hl, hw, h = g.half_length, g.half_width, g.body_height
        ox, oy, oth = pose
        c, s = math.cos(oth), math.sin(oth)
        dx, dy = cam.x - ox, cam.y - oy
        a, b = c * dx + s * dy, c * dy - s * dx  # the camera in the body's frame
        faces: list[tuple[int, list[Point]]] = []
        if a > hl:
            faces.append((AGENT_FRONT, [(hl, hw, 0), (hl, hw, h), (hl, -hw, h), (hl, -hw, 0)]))
        if a < -hl:
            faces.append((AGENT, [(-hl, hw, 0), (-hl, hw, h), (-hl, -hw, h), (-hl, -hw, 0)]))
        if b > hw:
            faces.append((AGENT, [(hl, hw, 0), (hl, hw, h), (-hl, hw, h), (-hl, hw, 0)]))
        if b < -hw:
            faces.append((AGENT, [(hl, -hw, 0), (hl, -hw, h), (-hl, -hw, h), (-hl, -hw, 0)]))
        if cam.z > h:
            faces.append((AGENT_TOP, [(hl, hw, h), (-hl, hw, h), (-hl, -hw, h), (hl, -hw, h)]))
        for label, corners in faces:
            self._polygon(lab, on_body(pose, corners), cam, label)
        m, mz = g.marker_offset, h + MARKER_LIFT
        for centre in on_body(pose, [(m, 0.0, mz), (-m, 0.0, mz)]):
            self._sphere(lab, centre, self.marker_radius, cam, MARKER)

    def _polygon(self, lab: NDArray[np.uint8], poly: list[Point], cam: Pose, label: int) -> None:
        pc = clip_plane([cam.to_camera(p) for p in poly], (0.0, 0.0, 1.0), NEAR)
        if len(pc) < 3:
            return
        g = self.geom
        fill_polygon(
            lab,
            [g.cx + g.fx * x / z for x, _, z in pc],
            [g.cy + g.fy * y / z for _, y, z in pc],
            label,
            self._cols,
        )

    def _segment(
        self, lab: NDArray[np.uint8], ends: tuple[Point, Point], cam: Pose, label: int
    ) -> None:
        """A one-pixel line between two points (so that a far, thin line stays unbroken)."""
        pc = clip_plane([cam.to_camera(p) for p in ends], (0.0, 0.0, 1.0), NEAR)
        if len(pc) < 2:
            return
        g = self.geom
        (x0, y0, z0), (x1, y1, z1) = pc[0], pc[-1]
        u0, v0 = g.cx + g.fx * x0 / z0, g.cy + g.fy * y0 / z0
        u1, v1 = g.cx + g.fx * x1 / z1, g.cy + g.fy * y1 / z1
        n = int(min(4 * (self.width + self.height), 2 * max(abs(u1 - u0), abs(v1 - v0)) + 2))
        t = np.linspace(0.0, 1.0, n)
        cols = np.floor(u0 + t * (u1 - u0)).astype(np.int64)
        rows = np.floor(v0 + t * (v1 - v0)).astype(np.int64)
        ok = (cols >= 0) & (cols < self.width) & (rows >= 0) & (rows < self.height)
        lab[rows[ok], cols[ok]] = label

    def _sphere(
        self, lab: NDArray[np.uint8], centre: Point, radius: float, cam: Pose, label: int
    ) -> None:
        """Ray-cast a sphere: the pixels whose ray meets it in front of the camera."""
        cx, cy, cz = cam.to_camera(centre)
        g = self.geom
        if cz + radius <= NEAR:
            return
        if cz - radius > NEAR:  # the projection of the cube around it bounds its image
            zs = (cz - radius, cz + radius)
            xs = [g.cx + g.fx * (cx + e) / z for e in (-radius, radius) for z in zs]
            ys = [g.cy + g.fy * (cy + e) / z for e in (-radius, radius) for z in zs]
            c0 = max(0, math.floor(min(xs) - 0.5))
            c1 = min(self.width, math.ceil(max(xs) + 0.5))
            r0 = max(0, math.floor(min(ys) - 0.5))
            r1 = min(self.height, math.ceil(max(ys) + 0.5))
            if c1 <= c0 or r1 <= r0:
                return
        else:
            r0, r1, c0, c1 = 0, self.height, 0, self.width
        rows, cols = slice(r0, r1), slice(c0, c1)
        dot = self._dxn[cols][None, :] * cx + (self._dyn[rows][:, None] * cy + cz)
        q = cx * cx + cy * cy + cz * cz - radius * radius
        # the ray t d meets the sphere where |t d - c| = radius: dd t^2 - 2 dot t + q = 0;
        # with the camera outside (q > 0) both roots have the sign of dot
        if q <= 0:
            lab[rows, cols] = label
            return
        hit = (dot * dot >= self._dd[rows, cols] * q) & (dot > 0)
        lab[rows, cols][hit] = label

    # -- top view ------------------------------------------------------------------------

    def top(self, snap: Snapshot, trail: Sequence[tuple[float, float]] | None = None) -> Image:
        """The field from above with every object, the learner's view and the ball's trail.

        Parameters
        ----------
        snap : Snapshot
        trail : sequence of (x, y), optional
            The ball's recent positions, oldest first.

        Returns
        -------
        ndarray of uint8, shape (rows, columns, 3)
            ``top_scale`` pixels per metre; ``x`` to the right, ``y`` up.
        """
        return self._top.draw(snap, trail or ())

    def fov_floor(self, learner: tuple[float, float, float], far: float = 50.0) -> FloatArray:
        """The floor the learner's camera sees, as a convex polygon (world x, y), shape (N, 2).

        The image rectangle's rays, cut to those that go down at least to the
        floor within ``far`` metres, met with the floor plane.
        """
        g = self.geom
        x, y, th = learner
        rot = camera_rotation(g, th)
        corners: list[Point] = [
            ((u - g.cx) / g.fx, (v - g.cy) / g.fy, 1.0)
            for u, v in ((0, 0), (g.width, 0), (g.width, g.height), (0, g.height))
        ]
        # the world dz of a camera ray d is rot[:, 2] . d; keep -dz >= cam_z / far
        nx, ny, nz = (-rot[:, 2]).tolist()
        down = clip_plane(corners, (nx, ny, nz), g.cam_z / far)
        if len(down) < 3:
            return np.zeros((0, 2))
        world = np.array(down) @ rot  # R^T d, as rows
        t = g.cam_z / -world[:, 2]
        return np.column_stack([x + t * world[:, 0], y + t * world[:, 1]])

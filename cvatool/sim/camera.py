"""The robots' pinhole camera: projection, occlusion and the observed features.

Camera model
------------
The optical centre sits above the robot's body centre at ``camera.height``;
the optical axis points along the robot's heading, tilted by ``camera.tilt_deg``
(negative = down).  With ``a`` the distance of a point ahead of the robot,
``b`` to its left and ``c`` above the optical centre, and tilt ``alpha``::

    Zc = a cos(alpha) + c sin(alpha)        (depth along the optical axis)
    Yc = a sin(alpha) - c cos(alpha)        (down in the image)
    Xc = -b                                 (right in the image)
    x  = W/2 + fx Xc / Zc,    y = H/2 + fy Yc / Zc

with ``fx = (W/2) / tan(fov_h/2)`` and ``fy = (H/2) / tan(fov_v/2)``; pixel
coordinates have their origin at the image's top-left corner, ``x`` to the
right and ``y`` down.  A point straight ahead on the floor at distance ``D``
lands on the column ``W/2`` at the row ``H/2 + fy tan(atan(h/D) + alpha)``.

Visibility rules (a feature that breaks one is NaN)
----------------------------------------------------
- A point is seen when it is in front of the camera (``Zc > 1e-6``), inside the
  image (``0 <= x <= W``, ``0 <= y <= H``) and not occluded.
- Occlusion: the other robot's body is a box (``robot.length`` x
  ``robot.width`` x ``robot.height``); a point is occluded when the straight
  segment from the optical centre to it passes through that box.  The ball is
  tested at its centre (a partly hidden ball counts as seen); the goal and the
  line are tested at their corners and ends only (a robot in front of the
  line's middle hides nothing); the ball itself occludes nothing, and a robot
  does not occlude its own camera (nor the floor just in front of it).
- Ball ``xc, yc``: the projection of the ball's centre.
- Goal ``xl, xr, yul, yur, ybl, ybr``: only when all four corners are seen
  (mirroring the line's rule: a goal cut by the image border would make the
  features jump, docs/notes.md, note 10); ``xl`` is the mean x of the two left corners (world
  ``y = +goal_width/2``, on the left whenever the goal is in front of the camera),
  ``xr`` likewise.
- Line ``xl, yl, xr, yr``: only when both ends are seen; ``l`` is the end at
  world ``y = +line_length/2``, the left one seen from the field facing the
  goal, like the goal's corners.  (Labelling the ends by image x instead would
  swap them, a jump, whenever the line is seen end-on.)
- Opponent ``m1x, m1y`` (front marker), ``m2x, m2y`` (rear marker): each marker
  on its own.  The markers are points 5 mm above the top of the body, at
  ``robot.marker_offset`` in front of and behind its centre.

Gaussian noise of ``camera.noise_px`` is added to every feature after these
rules (visibility is decided on the true positions).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .settings import Settings

FloatArray = NDArray[np.float64]

BALL_FEATURES = ("xc", "yc")
GOAL_FEATURES = ("xl", "xr", "yul", "yur", "ybl", "ybr")
LINE_FEATURES = ("xl", "yl", "xr", "yr")
AGENT_FEATURES = ("m1x", "m1y", "m2x", "m2y")
MARKER_LIFT = 0.005
"""Height of the markers above the body's top (m), so that the body never hides them."""


def feature_names(with_agent: bool) -> list[str]:
    """Return the log columns of the observation vector, in order.

    Parameters
    ----------
    with_agent : bool
        Whether the opponent's two markers are part of it.
    """
    names = [f"y.ball.{f}" for f in BALL_FEATURES]
    names += [f"y.goal.{f}" for f in GOAL_FEATURES]
    names += [f"y.line.{f}" for f in LINE_FEATURES]
    if with_agent:
        names += [f"y.agent.{f}" for f in AGENT_FEATURES]
    return names


@dataclass(frozen=True)
class CameraGeometry:
    """Constants of the projection, derived once from :class:`Settings`."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: float
    height: float
    cos_tilt: float
    sin_tilt: float
    cam_z: float
    static_x: FloatArray
    """World x of the static points: goal ul, bl, ur, br, line +y end, -y end."""
    static_y: FloatArray
    point_z: FloatArray
    """z of every point in order: ball, 4 goal corners, 2 line ends, 2 markers."""
    half_length: float
    half_width: float
    body_height: float
    marker_offset: float
    noise: float

    @classmethod
    def from_settings(cls, s: Settings) -> CameraGeometry:
        """Derive the geometry from the settings."""
        c, f, r = s.camera, s.field, s.robot
        gx = f.length / 2
        lx = gx - f.line_distance
        gw, ll = f.goal_width / 2, f.line_length / 2
        tilt = math.radians(c.tilt_deg)
        mz = r.height + MARKER_LIFT
        return cls(
            fx=(c.width_px / 2) / math.tan(math.radians(c.fov_h_deg) / 2),
            fy=(c.height_px / 2) / math.tan(math.radians(c.fov_v_deg) / 2),
            cx=c.width_px / 2,
            cy=c.height_px / 2,
            width=float(c.width_px),
            height=float(c.height_px),
            cos_tilt=math.cos(tilt),
            sin_tilt=math.sin(tilt),
            cam_z=c.height,
            static_x=np.array([gx, gx, gx, gx, lx, lx]),
            static_y=np.array([gw, gw, -gw, -gw, ll, -ll]),
            point_z=np.array(
                [s.ball.radius, f.goal_height, 0.0, f.goal_height, 0.0, 0.0, 0.0, mz, mz]
            ),
            half_length=r.length / 2,
            half_width=r.width / 2,
            body_height=r.height,
            marker_offset=r.marker_offset,
            noise=c.noise_px,
        )


def project(
    geom: CameraGeometry,
    px: FloatArray,
    py: FloatArray,
    pz: FloatArray,
    cam_x: FloatArray,
    cam_y: FloatArray,
    cam_cos: FloatArray,
    cam_sin: FloatArray,
) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    """Project world points into each camera's image.

    Parameters
    ----------
    geom : CameraGeometry
    px, py : ndarray, shape (B, P)
        World coordinates of P points for each of B cameras (m).
    pz : ndarray, shape (P,)
        Their heights (m).
    cam_x, cam_y, cam_cos, cam_sin : ndarray, shape (B,)
        Each camera's position and the cosine and sine of its heading.

    Returns
    -------
    x, y : ndarray, shape (B, P)
        Image coordinates (px); meaningless where ``inside`` is False.
    inside : ndarray of bool, shape (B, P)
        In front of the camera and within the image.
    """
    dx = px - cam_x[:, None]
    dy = py - cam_y[:, None]
    c = cam_cos[:, None]
    s = cam_sin[:, None]
    ahead = dx * c + dy * s
    left = dy * c - dx * s
    up = pz - geom.cam_z
    zc = ahead * geom.cos_tilt + up * geom.sin_tilt
    yc = ahead * geom.sin_tilt - up * geom.cos_tilt
    front = zc > 1e-6
    inv = 1.0 / np.where(front, zc, 1.0)
    x = geom.cx - geom.fx * left * inv
    y = geom.cy + geom.fy * yc * inv
    inside = front & (x >= 0.0) & (x <= geom.width) & (y >= 0.0) & (y <= geom.height)
    return x, y, inside


def occluded(
    geom: CameraGeometry,
    px: FloatArray,
    py: FloatArray,
    pz: FloatArray,
    cam_x: FloatArray,
    cam_y: FloatArray,
    box_x: FloatArray,
    box_y: FloatArray,
    box_cos: FloatArray,
    box_sin: FloatArray,
) -> NDArray[np.bool_]:
    """Whether the segment camera -> point crosses the other robot's body box.

    A slab test in the box's frame: the segment ``C + t (P - C)``, ``0 <= t <= 1``,
    is occluded when the box's entry parameter is below 1 and its exit above 0.

    Parameters
    ----------
    geom : CameraGeometry
    px, py : ndarray, shape (B, P)
        World coordinates of the points (m).
    pz : ndarray, shape (P,)
        Their heights (m); all must be below the camera.
    cam_x, cam_y : ndarray, shape (B,)
        The cameras' positions (m).
    box_x, box_y, box_cos, box_sin : ndarray, shape (B,)
        The occluding body's centre and heading.

    Returns
    -------
    ndarray of bool, shape (B, P)
    """
    c = box_cos[:, None]
    s = box_sin[:, None]
    # camera and points in the box's frame
    ccx = cam_x - box_x
    ccy = cam_y - box_y
    cl_x = (ccx * box_cos + ccy * box_sin)[:, None]
    cl_y = (ccy * box_cos - ccx * box_sin)[:, None]
    qx = px - box_x[:, None]
    qy = py - box_y[:, None]
    dl_x = qx * c + qy * s - cl_x
    dl_y = qy * c - qx * s - cl_y
    hl, hw = geom.half_length, geom.half_width
    with np.errstate(divide="ignore", invalid="ignore"):
        ax = (-hl - cl_x) / dl_x
        bx = (hl - cl_x) / dl_x
        ay = (-hw - cl_y) / dl_y
        by = (hw - cl_y) / dl_y
    dz = pz - geom.cam_z  # < 0: every point is below the camera
    t_top = (geom.body_height - geom.cam_z) / dz
    t_floor = -geom.cam_z / dz
    t_in = np.maximum(np.maximum(np.minimum(ax, bx), np.minimum(ay, by)), t_top)
    t_out = np.minimum(np.minimum(np.maximum(ax, bx), np.maximum(ay, by)), t_floor)
    hit: NDArray[np.bool_] = (t_in < t_out) & (t_in < 1.0) & (t_out > 0.0)
    return hit


def observe(
    geom: CameraGeometry,
    rng: np.random.Generator,
    cam: tuple[FloatArray, FloatArray, FloatArray, FloatArray],
    ball: tuple[FloatArray, FloatArray],
    other: tuple[FloatArray, FloatArray, FloatArray, FloatArray] | None,
    with_agent: bool,
) -> FloatArray:
    """Return each camera's feature vector (ball, goal, line[, agent]) with NaN.

    Parameters
    ----------
    geom : CameraGeometry
    rng : numpy.random.Generator
        Draws the feature noise (one normal per feature and camera, always).
    cam : tuple of 4 ndarrays, shape (B,)
        The observing robots' x, y, cos(heading), sin(heading).
    ball : tuple of 2 ndarrays, shape (B,)
        The ball's x, y.
    other : tuple of 4 ndarrays, shape (B,), or None
        The other robot's x, y, cos, sin (it occludes, and carries the markers);
        None when there is no other robot.
    with_agent : bool
        Append the other robot's markers (requires ``other``).

    Returns
    -------
    ndarray, shape (B, F)
        F = 12, or 16 with the agent; columns as :func:`feature_names`.
    """
    cx, cy, cc, cs = cam
    n = cx.shape[0]
    npts = 9 if with_agent else 7
    px = np.empty((n, npts))
    py = np.empty((n, npts))
    px[:, 0] = ball[0]
    py[:, 0] = ball[1]
    px[:, 1:7] = geom.static_x
    py[:, 1:7] = geom.static_y
    pz = geom.point_z[:npts]
    if with_agent:
        assert other is not None
        ox, oy, oc, os_ = other
        m = geom.marker_offset
        px[:, 7] = ox + m * oc
        py[:, 7] = oy + m * os_
        px[:, 8] = ox - m * oc
        py[:, 8] = oy - m * os_
    x, y, seen = project(geom, px, py, pz, cx, cy, cc, cs)
    if other is not None:
        seen &= ~occluded(geom, px, py, pz, cx, cy, *other)
    nf = 16 if with_agent else 12
    out = np.full((n, nf), np.nan)
    ok = seen[:, 0]
    out[ok, 0] = x[ok, 0]
    out[ok, 1] = y[ok, 0]
    ok = seen[:, 1] & seen[:, 2] & seen[:, 3] & seen[:, 4]
    if ok.any():
        out[ok, 2] = 0.5 * (x[ok, 1] + x[ok, 2])
        out[ok, 3] = 0.5 * (x[ok, 3] + x[ok, 4])
        out[ok, 4] = y[ok, 1]
        out[ok, 5] = y[ok, 3]
        out[ok, 6] = y[ok, 2]
        out[ok, 7] = y[ok, 4]
    ok = seen[:, 5] & seen[:, 6]
    out[ok, 8] = x[ok, 5]
    out[ok, 9] = y[ok, 5]
    out[ok, 10] = x[ok, 6]
    out[ok, 11] = y[ok, 6]
    if with_agent:
        for j, col in ((7, 12), (8, 14)):
            ok = seen[:, j]
            out[ok, col] = x[ok, j]
            out[ok, col + 1] = y[ok, j]
    out += geom.noise * rng.standard_normal((n, nf))
    return out

"""Rasterising primitives for :mod:`cvatool.sim.render`: convex polygons, near-plane clipping.

Pixel convention (the camera model's, :mod:`cvatool.sim.camera`): the image's
top-left corner is ``(0, 0)``, ``x`` to the right and ``y`` down; pixel
``(row r, column c)`` covers ``[c, c+1] x [r, r+1]`` and is filled when its
centre ``(c + 0.5, r + 0.5)`` lies inside the shape (the usual top-left fill
rule: a centre exactly on a left or top edge is in, on a right or bottom edge
out, so that two polygons sharing an edge never both claim a pixel).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
Point = tuple[float, float, float]
Spans = tuple[int, int, NDArray[np.int16], NDArray[np.int16]]
"""First row, end row (exclusive), and per row the first and end column (exclusive)."""
_CENTRES = np.arange(8192, dtype=np.float64) + 0.5


def spans(xs: list[float], ys: list[float], height: int, width: int) -> Spans | None:
    """The pixel rows and column spans covered by a convex polygon.

    The polygon's two monotone chains, from its top vertex to its bottom one,
    are its left and right boundaries; each is interpolated at the row centres.

    Parameters
    ----------
    xs, ys : list of float
        Vertices in order (either orientation), in pixel coordinates.
    height, width : int
        Image size (at most 8192); the spans are clipped to it.

    Returns
    -------
    (r0, r1, c0, c1) or None
        Rows ``r0 <= r < r1``; in row ``r``, the columns ``c0[r - r0] <= c <
        c1[r - r0]``.  None when no pixel centre is covered.
    """
    n = len(xs)
    if n < 3 or not math.isfinite(sum(xs) + sum(ys)):
        return None
    ymin, ymax = min(ys), max(ys)
    r0 = max(0, math.ceil(ymin - 0.5))
    r1 = min(height, math.ceil(ymax - 0.5))
    if r1 <= r0 or min(xs) >= width or max(xs) <= 0:
        return None
    top, bottom = ys.index(ymin), ys.index(ymax)
    i, fy, fx = top, [ymin], [xs[top]]
    while i != bottom:
        i = (i + 1) % n
        fy.append(ys[i])
        fx.append(xs[i])
    i, by, bx = top, [ymin], [xs[top]]
    while i != bottom:
        i = (i - 1) % n
        by.append(ys[i])
        bx.append(xs[i])
    yc = _CENTRES[r0:r1]
    xa = np.interp(yc, fy, fx)
    xb = np.interp(yc, by, bx)
    lo = np.minimum(xa, xb)
    hi = np.maximum(xa, xb, out=xa)
    return r0, r1, _column(lo, width), _column(hi, width)


def _column(x: FloatArray, width: int) -> NDArray[np.int16]:
    """The first pixel column whose centre is at or right of ``x``, clipped to [0, width]."""
    x -= 0.5
    np.ceil(x, out=x)
    np.maximum(x, 0.0, out=x)
    np.minimum(x, float(width), out=x)
    return x.astype(np.int16)


def span_mask(sp: Spans, cols: NDArray[np.int16]) -> tuple[slice, slice, NDArray[np.bool_]]:
    """The covered pixels of :func:`spans` as a boolean mask over their bounding box.

    Parameters
    ----------
    sp : Spans
    cols : ndarray of int16, shape (W,)
        ``arange(W)``.

    Returns
    -------
    rows, columns : slice
        The bounding box.
    mask : ndarray of bool, shape (rows, columns)
    """
    r0, r1, c0, c1 = sp
    a = int(c0.min())
    b = int(c1.max())
    if b <= a:
        return slice(r0, r0), slice(0, 0), np.zeros((0, 0), dtype=bool)
    cc = cols[a:b]
    mask = (cc >= c0[:, None]) & (cc < c1[:, None])
    return slice(r0, r1), slice(a, b), mask


def fill_polygon(
    image: NDArray[np.generic],
    xs: list[float],
    ys: list[float],
    value: object,
    cols: NDArray[np.int16],
) -> None:
    """Set the pixels of ``image`` (H, W[, C]) whose centre is in a convex polygon to ``value``."""
    sp = spans(xs, ys, image.shape[0], image.shape[1])
    if sp is None:
        return
    rows, columns, mask = span_mask(sp, cols)
    if mask.size == 0:
        return
    view = image[rows, columns]
    if image.ndim == 3:
        view[mask] = value  # type: ignore[assignment]
    else:
        np.copyto(view, value, where=mask)  # type: ignore[arg-type]


def clip_plane(points: list[Point], normal: Point, offset: float) -> list[Point]:
    """Clip a convex polygon to the half-space ``normal . p >= offset``.

    Sutherland-Hodgman against one plane: the result is convex again.  With
    ``normal = (0, 0, 1)`` and ``offset = near`` in camera coordinates it removes
    the part of the polygon behind the camera (which would project mirrored).
    Plain Python: the polygons have a handful of vertices.

    Parameters
    ----------
    points : list of (x, y, z)
        Vertices in order.
    normal : (x, y, z)
    offset : float

    Returns
    -------
    list of (x, y, z)
        Empty when the polygon lies wholly outside the half-space.
    """
    nx, ny, nz = normal
    side = [nx * p[0] + ny * p[1] + nz * p[2] - offset for p in points]
    if min(side) >= 0:
        return points
    if max(side) < 0:
        return []
    out: list[Point] = []
    n = len(points)
    for i in range(n):
        j = (i + 1) % n
        p, q = points[i], points[j]
        if side[i] >= 0:
            out.append(p)
        if (side[i] >= 0) != (side[j] >= 0):
            t = side[i] / (side[i] - side[j])
            out.append(
                (p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1]), p[2] + t * (q[2] - p[2]))
            )
    return out


def disc_mask(
    cx: float, cy: float, radius: float, height: int, width: int
) -> tuple[slice, slice, NDArray[np.bool_]] | None:
    """Pixels whose centre lies within ``radius`` of ``(cx, cy)``, as a mask over their box."""
    r0 = max(0, math.ceil(cy - radius - 0.5))
    r1 = min(height, math.ceil(cy + radius - 0.5) + 1)
    c0 = max(0, math.ceil(cx - radius - 0.5))
    c1 = min(width, math.ceil(cx + radius - 0.5) + 1)
    if r1 <= r0 or c1 <= c0:
        return None
    yy = (np.arange(r0, r1) + 0.5 - cy)[:, None]
    xx = np.arange(c0, c1) + 0.5 - cx
    return slice(r0, r1), slice(c0, c1), yy * yy + xx * xx <= radius * radius

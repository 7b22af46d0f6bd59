"""The top view of :meth:`cvatool.sim.render.Renderer.top`: the field from above.

Its static background (walls, field, goal, line) is drawn once; each picture
adds the learner's field of view (the field lightened), the ball's trail, the
robots with their headings, the opponent's markers and the ball.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ._raster import disc_mask, fill_polygon, span_mask, spans
from ._scene import COLOURS, Image, on_body

if TYPE_CHECKING:
    from .render import Renderer, Snapshot


class TopView:
    """The top view's static background and drawing, for :meth:`Renderer.top`."""

    def __init__(self, r: Renderer, scale: float, margin: float, half_line: float) -> None:
        f = r.settings.field
        self.r, self.scale = r, scale
        self.x0, self.y0 = f.length / 2 + margin, f.width / 2 + margin
        self.w = int(round((f.length + 2 * margin) * scale))
        self.h = int(round((f.width + 2 * margin) * scale))
        self.cols = np.arange(self.w + 1, dtype=np.int16)
        hx, hy, wt = f.length / 2, f.width / 2, min(0.05, margin)
        img = np.empty((self.h, self.w, 3), dtype=np.uint8)
        img[:] = COLOURS["background"]
        self.rect(img, -hx - wt, hx + wt, -hy - wt, hy + wt, COLOURS["wall"])
        self.rect(img, -hx, hx, -hy, hy, COLOURS["field"])
        self.rect(img, hx, hx + wt, -f.goal_width / 2, f.goal_width / 2, COLOURS["goal"])
        lx = hx - f.line_distance
        self.rect(
            img,
            lx - half_line,
            lx + half_line,
            -f.line_length / 2,
            f.line_length / 2,
            COLOURS["line"],
        )
        self.base = img
        # the field lightened where the camera sees it, blended once
        lit = img.astype(np.float64)
        lit += 0.3 * (np.array(COLOURS["fov"], dtype=np.float64) - lit)
        self.lit = np.rint(lit).astype(np.uint8)
        inside = np.zeros((self.h, self.w), dtype=bool)
        self.rect(inside, -hx, hx, -hy, hy, True)
        self.lit[~inside] = img[~inside]

    def px(self, x: float, y: float) -> tuple[float, float]:
        """Pixel coordinates (column, row) of a world point."""
        return (x + self.x0) * self.scale, (self.y0 - y) * self.scale

    def rect(
        self, img: NDArray[np.generic], x0: float, x1: float, y0: float, y1: float, colour: object
    ) -> None:
        u0, v0 = self.px(x0, y0)
        u1, v1 = self.px(x1, y1)
        fill_polygon(img, [u0, u1, u1, u0], [v0, v0, v1, v1], colour, self.cols)

    def poly(
        self, img: Image, pts: Sequence[tuple[float, float]], colour: tuple[int, int, int] | None
    ) -> None:
        """Fill a convex polygon with ``colour``, or with the lightened field when None."""
        uv = [self.px(x, y) for x, y in pts]
        sp = spans([u for u, _ in uv], [v for _, v in uv], self.h, self.w)
        if sp is None:
            return
        rows, cols, mask = span_mask(sp, self.cols)
        if mask.size == 0:
            return
        if colour is None:
            np.copyto(img[rows, cols], self.lit[rows, cols], where=mask[:, :, None])
        else:
            img[rows, cols][mask] = colour

    def disc(
        self,
        img: Image,
        x: float,
        y: float,
        radius: float,
        colour: tuple[int, int, int],
        alpha: float = 1.0,
    ) -> None:
        u, v = self.px(x, y)
        found = disc_mask(u, v, radius * self.scale, self.h, self.w)
        if found is not None:
            rows, cols, mask = found
            _paint(img[rows, cols], mask, colour, alpha)

    def robot(
        self,
        img: Image,
        pose: tuple[float, float, float],
        body: tuple[int, int, int],
        front: tuple[int, int, int],
    ) -> None:
        g = self.r.geom
        hl, hw = g.half_length, g.half_width
        for pts, colour in (
            ([(hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw)], body),
            ([(hl, 0.0), (0.1 * hl, 0.75 * hw), (0.1 * hl, -0.75 * hw)], front),
        ):
            world = on_body(pose, [(a, b, 0.0) for a, b in pts])
            self.poly(img, [(p[0], p[1]) for p in world], colour)

    def draw(self, snap: Snapshot, trail: Sequence[tuple[float, float]]) -> Image:
        img = self.base.copy()
        fov = self.r.fov_floor(snap.learner)
        if len(fov) >= 3:
            self.poly(img, fov.tolist(), None)
        n = len(trail)
        radius = self.r.settings.ball.radius
        for i, (tx, ty) in enumerate(trail):
            self.disc(img, tx, ty, 0.3 * radius, COLOURS["ball"], 0.15 + 0.5 * (i + 1) / n)
        if snap.agent is not None:
            self.robot(img, snap.agent, COLOURS["agent"], COLOURS["agent_front"])
            m = self.r.geom.marker_offset
            for p in on_body(snap.agent, [(m, 0.0, 0.0), (-m, 0.0, 0.0)]):
                self.disc(img, p[0], p[1], self.r.marker_radius, COLOURS["marker"])
        self.robot(img, snap.learner, COLOURS["learner"], COLOURS["learner_front"])
        self.disc(img, snap.ball[0], snap.ball[1], radius, COLOURS["ball"])
        return img


def _paint(
    view: Image, mask: NDArray[np.bool_], colour: tuple[int, int, int], alpha: float
) -> None:
    if alpha >= 1.0:
        view[mask] = colour
        return
    old = view[mask].astype(np.float64)
    view[mask] = np.rint(old + alpha * (np.asarray(colour, np.float64) - old)).astype(np.uint8)

"""A scalar (pure-Python) step of one world, for :class:`~cvatool.sim.SoccerEnv`'s speed.

numpy costs about a microsecond per call whatever the array size, and a batched
step makes a few hundred calls: fine for B = 1024, too slow for B = 1.  This
module repeats :meth:`World.move_robots`, :meth:`World.roll_ball`,
:meth:`World.kick`, :meth:`World.walls` and :func:`camera.observe` operation
for operation on Python floats, drawing the same random numbers in the same
order, so that a :class:`SoccerEnv` and a ``VecSoccerEnv(1)`` given the same
seed follow the same trajectory up to the last bits of the transcendental
functions (``math`` versus numpy); ``tests/test_sim_env.py`` checks it.
Resets and the rare events (a goal's new ball, a random roll) go through the
batched code on the shared :class:`World`.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from .camera import CameraGeometry
from .world import World

FloatArray = NDArray[np.float64]


class ScalarWorld:
    """One world's state as Python floats, stepped without numpy.

    Parameters
    ----------
    world : World
        A batch of one; :meth:`load` copies its state in, :meth:`store` back.
    geom : CameraGeometry
    """

    def __init__(self, world: World, geom: CameraGeometry) -> None:
        assert world.n == 1
        self.w = world
        self.g = geom
        s = world.settings
        self.nr = world.n_robots
        # per robot: row 0 the learner's arcs, row 1 the opponent's (World._arcs)
        k = len(world._fwd)
        self.fwd, self.left, self.dth = (
            [a[i * k : (i + 1) * k].tolist() for i in range(self.nr)] for a in world._arcs
        )
        self.xw, self.yw = world._xw, world._yw
        self.hl, self.hw = world._hl, world._hw
        self.mouth, self.r, self.col2 = world._mouth, world._r, world._col2
        self.cancel_both = s.robot.collision_rule == "cancel-both"
        self.inv_dt = 1.0 / s.dt
        self.dt = s.dt
        self.friction = s.ball.friction
        self.e_kick = s.ball.kick_restitution
        self.e_wall = s.ball.wall_restitution
        self.static = list(
            zip(
                geom.static_x.tolist(),
                geom.static_y.tolist(),
                geom.point_z[1:7].tolist(),
                strict=True,
            )
        )
        self.pz = geom.point_z.tolist()
        # every point is below the camera: the z slab of the occluding box, per point
        self.t_top = [(geom.body_height - geom.cam_z) / (z - geom.cam_z) for z in self.pz]
        self.t_floor = [-geom.cam_z / (z - geom.cam_z) for z in self.pz]
        self.bound2 = geom.half_length**2 + geom.half_width**2
        self.load()

    def load(self) -> None:
        """Copy the state from the shared :class:`World`."""
        w = self.w
        self.rx = w.rx[0].tolist()
        self.ry = w.ry[0].tolist()
        self.th = w.th[0].tolist()
        self.rc = w.rc[0].tolist()
        self.rs = w.rs[0].tolist()
        self.rvx = w.rvx[0].tolist()
        self.rvy = w.rvy[0].tolist()
        self.bx, self.by = float(w.bx[0]), float(w.by[0])
        self.bvx, self.bvy = float(w.bvx[0]), float(w.bvy[0])

    def store(self) -> None:
        """Copy the state back into the shared :class:`World`."""
        w = self.w
        w.rx[0], w.ry[0], w.th[0] = self.rx, self.ry, self.th
        w.rc[0], w.rs[0], w.rvx[0], w.rvy[0] = self.rc, self.rs, self.rvx, self.rvy
        w.bx[0], w.by[0], w.bvx[0], w.bvy[0] = self.bx, self.by, self.bvx, self.bvy

    def _move(self, r: int, a: int) -> tuple[float, float, float, float, float]:
        f, lf = self.fwd[r][a], self.left[r][a]
        c, s = self.rc[r], self.rs[r]
        t = self.th[r] + self.dth[r][a]
        ct, st = math.cos(t), math.sin(t)
        act, ast = abs(ct), abs(st)
        ex = self.xw - (self.hl * act + self.hw * ast)
        ey = self.yw - (self.hl * ast + self.hw * act)
        x = min(max(self.rx[r] + c * f - s * lf, -ex), ex)
        y = min(max(self.ry[r] + s * f + c * lf, -ey), ey)
        return x, y, t, ct, st

    def move_robots(self, actions: list[int]) -> bool:
        """:meth:`World.move_robots` for one world; returns the collision flag.

        With actuator lag or slip (``robot.lag``, ``robot.slip_*``) the step goes
        through the batched code on the shared :class:`World`.
        """
        if self.w.dynamic:
            self.store()
            hit = bool(self.w.move_robots(np.array([actions], dtype=np.int64))[0])
            self.load()
            return hit
        k = self.inv_dt
        tau, pi = 2 * math.pi, math.pi
        x0, y0, t0, c0, s0 = self._move(0, actions[0])
        if self.nr == 1:
            self.rvx = [(x0 - self.rx[0]) * k]
            self.rvy = [(y0 - self.ry[0]) * k]
            self.rx, self.ry, self.rc, self.rs = [x0], [y0], [c0], [s0]
            self.th = [(t0 + pi) % tau - pi]
            return False
        if self.cancel_both:
            x1, y1, t1, c1, s1 = self._move(1, actions[1])
            if (x0 - x1) ** 2 + (y0 - y1) ** 2 < self.col2:
                # cancelled: the robots stay where they were, at rest
                self.rvx = [0.0, 0.0]
                self.rvy = [0.0, 0.0]
                self.th = [(t + pi) % tau - pi for t in self.th]
                return True
            collided = False
        else:
            # cancel-approach: the learner against the opponent's pose before the step,
            # then the opponent against the learner's resolved pose
            ox, oy = self.rx[1], self.ry[1]
            collided = (x0 - ox) ** 2 + (y0 - oy) ** 2 < self.col2
            if collided:
                x0, y0, t0, c0, s0 = self._slide(0, x0, y0, t0, c0, s0, ox, oy)
            x1, y1, t1, c1, s1 = self._move(1, actions[1])
            if (x1 - x0) ** 2 + (y1 - y0) ** 2 < self.col2:
                collided = True
                x1, y1, t1, c1, s1 = self._slide(1, x1, y1, t1, c1, s1, x0, y0)
        self.rvx = [(x0 - self.rx[0]) * k, (x1 - self.rx[1]) * k]
        self.rvy = [(y0 - self.ry[0]) * k, (y1 - self.ry[1]) * k]
        self.rx, self.ry, self.rc, self.rs = [x0, x1], [y0, y1], [c0, c1], [s0, s1]
        self.th = [(t0 + pi) % tau - pi, (t1 + pi) % tau - pi]
        return collided

    def _slide(
        self, r: int, x: float, y: float, t: float, ct: float, st: float, ox: float, oy: float
    ) -> tuple[float, float, float, float, float]:
        """:meth:`World._cancel_approach` for robot ``r`` against the other at ``(ox, oy)``."""
        xr, yr = self.rx[r], self.ry[r]
        gx, gy = xr - ox, yr - oy
        inv = 1.0 / max(math.hypot(gx, gy), 1e-12)
        gx, gy = gx * inv, gy * inv
        mx, my = x - xr, y - yr
        along = min(mx * gx + my * gy, 0.0)
        act, ast = abs(ct), abs(st)
        ex = self.xw - (self.hl * act + self.hw * ast)
        ey = self.yw - (self.hl * ast + self.hw * act)
        px = min(max(xr + mx - along * gx, -ex), ex)
        py = min(max(yr + my - along * gy, -ey), ey)
        if (px - ox) ** 2 + (py - oy) ** 2 < self.col2:
            return xr, yr, self.th[r], self.rc[r], self.rs[r]
        return px, py, t, ct, st

    def roll_ball(self) -> None:
        """:meth:`World.roll_ball` for one world."""
        dt, a = self.dt, self.friction
        sp = math.hypot(self.bvx, self.bvy)
        if sp <= 0:
            self.bvx = self.bvx * 0.0
            self.bvy = self.bvy * 0.0
            return
        sp1 = max(sp - a * dt, 0.0)
        if a > 0:
            dist = 0.5 * (sp + sp1) * dt if sp1 > 0 else sp * sp / (2 * a)
        else:
            dist = sp * dt
        inv = 1.0 / sp
        step = dist * inv
        self.bx = self.bx + self.bvx * step
        self.by = self.by + self.bvy * step
        keep = sp1 * inv
        self.bvx = self.bvx * keep
        self.bvy = self.bvy * keep

    def kick(self) -> list[bool]:
        """:meth:`World.kick` for one world; which robot touched the ball."""
        r = self.r
        hl, hw = self.hl, self.hw
        found: list[tuple[float, float, float, float]] = []
        touched = []
        for i in range(self.nr):
            dx, dy = self.bx - self.rx[i], self.by - self.ry[i]
            c, s = self.rc[i], self.rs[i]
            lx = c * dx + s * dy
            ly = c * dy - s * dx
            ex = lx - min(max(lx, -hl), hl)
            ey = ly - min(max(ly, -hw), hw)
            d2 = ex * ex + ey * ey
            hit = d2 < r * r
            touched.append(hit)
            if not hit:
                continue
            dist = math.sqrt(d2)
            if dist < 1e-12:
                pen_x, pen_y = hl - abs(lx), hw - abs(ly)
                if pen_x <= pen_y:
                    nlx, nly, depth = (1.0 if lx >= 0 else -1.0), 0.0, r + pen_x
                else:
                    nlx, nly, depth = 0.0, (1.0 if ly >= 0 else -1.0), r + pen_y
            else:
                inv = 1.0 / dist
                nlx, nly, depth = ex * inv, ey * inv, r - dist
            nx = c * nlx - s * nly
            ny = s * nlx + c * nly
            vn = (self.bvx - self.rvx[i]) * nx + (self.bvy - self.rvy[i]) * ny
            imp = -(1 + self.e_kick) * vn if vn < 0 else 0.0
            found.append((nx, ny, imp, depth))
        if found:
            sx = sum(imp * nx for nx, _, imp, _ in found)
            sy = sum(imp * ny for _, ny, imp, _ in found)
            px = sum(d * nx for nx, _, _, d in found)
            py = sum(d * ny for _, ny, _, d in found)
            self.bvx = self.bvx + sx
            self.bvy = self.bvy + sy
            self.bx = self.bx + px
            self.by = self.by + py
        return touched

    def walls(self) -> bool:
        """:meth:`World.walls` for one world; whether it is a goal."""
        e = self.e_wall
        xm, ym = self.xw - self.r, self.yw - self.r
        bx, by, bvx, bvy = self.bx, self.by, self.bvx, self.bvy
        mouth = abs(by) < self.mouth
        if bx > xm and not mouth:
            bx, bvx = 2 * xm - bx, -e * abs(bvx)
        elif bx < -xm:
            bx, bvx = -2 * xm - bx, e * abs(bvx)
        if by > ym:
            by, bvy = 2 * ym - by, -e * abs(bvy)
        elif by < -ym:
            by, bvy = -2 * ym - by, e * abs(bvy)
        hi = math.inf if abs(by) < self.mouth else xm
        self.bx = min(max(bx, -xm), hi)
        self.by = min(max(by, -ym), ym)
        self.bvx, self.bvy = bvx, bvy
        return self.bx > self.xw and abs(self.by) < self.mouth

    def observe(self, rng: np.random.Generator, with_agent: bool) -> FloatArray:
        """:func:`camera.observe` of the learner's camera, for one world."""
        g = self.g
        cx, cy, c, s = self.rx[0], self.ry[0], self.rc[0], self.rs[0]
        pts = [(self.bx, self.by, self.pz[0]), *self.static]
        if with_agent:
            ox, oy, oc, os_ = self.rx[1], self.ry[1], self.rc[1], self.rs[1]
            m = g.marker_offset
            mz = self.pz[7]
            pts.append((ox + m * oc, oy + m * os_, mz))
            pts.append((ox - m * oc, oy - m * os_, mz))
        occ = self.nr == 2
        if occ:
            bxo, byo, bco, bso = self.rx[1], self.ry[1], self.rc[1], self.rs[1]
            ccx, ccy = cx - bxo, cy - byo
            clx = ccx * bco + ccy * bso
            cly = ccy * bco - ccx * bso
        xs, ys, seen = [], [], []
        fx, fy, ccx0, ccy0 = g.fx, g.fy, g.cx, g.cy
        ct, st, hz, wd, ht = g.cos_tilt, g.sin_tilt, g.cam_z, g.width, g.height
        for j, (px, py, pz) in enumerate(pts):
            dx, dy = px - cx, py - cy
            ahead = dx * c + dy * s
            left = dy * c - dx * s
            up = pz - hz
            zc = ahead * ct + up * st
            yc = ahead * st - up * ct
            front = zc > 1e-6
            inv = 1.0 / (zc if front else 1.0)
            x = ccx0 - fx * left * inv
            y = ccy0 + fy * yc * inv
            ok = front and 0.0 <= x <= wd and 0.0 <= y <= ht
            if ok and occ:
                ok = not self._occluded(j, px, py, bxo, byo, bco, bso, clx, cly)
            xs.append(x)
            ys.append(y)
            seen.append(ok)
        nan = math.nan
        out = [nan] * (16 if with_agent else 12)
        if seen[0]:
            out[0], out[1] = xs[0], ys[0]
        if seen[1] and seen[2] and seen[3] and seen[4]:
            out[2:8] = [0.5 * (xs[1] + xs[2]), 0.5 * (xs[3] + xs[4]), ys[1], ys[3], ys[2], ys[4]]
        if seen[5] and seen[6]:
            out[8:12] = [xs[5], ys[5], xs[6], ys[6]]
        if with_agent:
            if seen[7]:
                out[12], out[13] = xs[7], ys[7]
            if seen[8]:
                out[14], out[15] = xs[8], ys[8]
        arr = np.array(out)
        arr += g.noise * rng.standard_normal(arr.shape[0])
        return arr

    def _occluded(
        self,
        j: int,
        px: float,
        py: float,
        bx: float,
        by: float,
        c: float,
        s: float,
        clx: float,
        cly: float,
    ) -> bool:
        """:func:`camera.occluded` for one point (2-D bounding-circle test first)."""
        qx, qy = px - bx, py - by
        dlx = qx * c + qy * s - clx
        dly = qy * c - qx * s - cly
        # closest approach of the 2-D segment to the box's centre (the origin here)
        dd = dlx * dlx + dly * dly
        t = -(clx * dlx + cly * dly) / dd if dd > 0 else 0.0
        t = min(max(t, 0.0), 1.0)
        ex, ey = clx + t * dlx, cly + t * dly
        if ex * ex + ey * ey > self.bound2 * 1.0001:
            return False
        hl, hw = self.hl, self.hw
        inf = math.inf
        if dlx != 0.0:
            ax, bxx = (-hl - clx) / dlx, (hl - clx) / dlx
        else:
            ax, bxx = (-inf, inf) if -hl < clx < hl else (inf, inf)
        if dly != 0.0:
            ay, byy = (-hw - cly) / dly, (hw - cly) / dly
        else:
            ay, byy = (-inf, inf) if -hw < cly < hw else (inf, inf)
        t_in = max(min(ax, bxx), min(ay, byy), self.t_top[j])
        t_out = min(max(ax, bxx), max(ay, byy), self.t_floor[j])
        return bool(t_in < t_out and t_in < 1.0 and t_out > 0.0)

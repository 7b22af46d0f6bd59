"""The soccer world's physics, batched over B environments in numpy.

Robots (index 0 = learner, 1 = opponent when there is one)
-----------------------------------------------------------
4-wheel steering with the front and rear wheels steered opposite ways by
``delta = sign(v) * phi * steer``.  The forward speed is ``s = v * robot.speed``
and the yaw rate ``omega = 2 s tan(delta) / L = 2 |s| tan(phi * steer) / L``:
``phi = +1`` turns left (counter-clockwise) whether driving forward or back, the
turning radius of every turning action is ``L / (2 tan(steer))`` (0.567 m by
default) and the turn rate is linear in ``u = (v, phi)`` over the 7 actions.
A step integrates the arc exactly (constant ``s`` and ``omega`` for ``dt``).
The opponent uses ``opponent.speed`` and ``opponent.steer_deg`` instead when
they are set (:meth:`Settings.opponent_robot`; by default they are not); the
learner in the ``explore`` task drives at the identification gait
``explore.speed`` / ``explore.steer_deg`` (:meth:`Settings.learner_robot`).

Optional effects of a real robot, on every robot alike (off by default, they
did not help reproduce the paper, ``docs/reproduction-variants.md``):
``robot.lag`` (first-order actuator lag of the speed and the wheel angle),
``robot.slip_speed`` and ``robot.slip_yaw`` (slowly varying factors
``1 + xi`` on the speed and the yaw rate, ``xi`` an Ornstein-Uhlenbeck process of
standard deviation ``slip_*`` and correlation time ``robot.slip_time``).  With
any of them on, a step integrates the arc of the step's mean speed and wheel
angle.

After the move, a robot is pushed back inside the walls (its body's bounding
box must stay in the field; robots cannot enter the goal).  Robots collide as
discs of ``robot.collision_radius``; a step in which a proposed move would
make them overlap is flagged as a collision, and ``robot.collision_rule``
says what happens to the moves.  ``cancel-approach`` (the default): the
learner, then the opponent, loses only the part of its translation that
approaches the other robot; it keeps its turn and the rest of its
translation, so a robot in contact can still turn away and drive off.
``cancel-both`` (the former world's rule): both moves are cancelled whole,
turns included, which locks an opponent that keeps a turning action pressed
against the learner (car steering turns only while driving).  Either way
robots never overlap.

Ball
----
Rolling friction decelerates it at ``ball.friction`` until rest (exact
constant-deceleration integration within a step).  On a wall it is reflected
with ``ball.wall_restitution``; there is no wall in the goal's mouth
(``|y| < goal_width / 2``) and a goal is the ball's centre crossing the goal line
``x = length / 2`` there.  Kicks: where the ball overlaps a robot's rectangular
body, it is pushed out along the contact normal and, if it approaches the body
(relative to the robot's translational velocity over the step; the body's
rotation is neglected), its normal relative velocity is reversed and scaled by
``ball.kick_restitution`` (the robot's mass is taken as infinite).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ._actions import ACTIONS as ACTIONS
from ._actions import STOP as STOP
from ._actions import BoolArray, FloatArray, IntArray
from ._actions import action_id as action_id
from ._actions import arc_table as arc_table
from ._actions import check_actions as check_actions
from .settings import RobotSettings, Settings


class World:
    """The state of B worlds: robots' poses and velocities, the ball's state.

    Parameters
    ----------
    n : int
        Number of environments B.
    n_robots : int
        1 (learner only) or 2 (learner and opponent).
    settings : Settings
    learner : RobotSettings, optional
        The learner's kinematics (default ``settings.robot``; the ``explore``
        task passes its identification gait).
    rng : numpy.random.Generator, optional
        Draws the slip processes (used only when ``robot.slip_*`` > 0).

    Attributes
    ----------
    rx, ry, th, rc, rs : ndarray, shape (B, R)
        Robot positions (m), headings (rad) and their cosine and sine.
    rvx, rvy : ndarray, shape (B, R)
        Robot velocities over the last step (m/s).
    bx, by, bvx, bvy : ndarray, shape (B,)
        Ball position (m) and velocity (m/s).
    """

    def __init__(
        self,
        n: int,
        n_robots: int,
        settings: Settings,
        learner: RobotSettings | None = None,
        rng: np.random.Generator | None = None,
    ) -> None:
        self.n = n
        self.n_robots = n_robots
        self.settings = settings
        shape = (n, n_robots)
        self.rx = np.zeros(shape)
        self.ry = np.zeros(shape)
        self.th = np.zeros(shape)
        self.rc = np.ones(shape)
        self.rs = np.zeros(shape)
        self.rvx = np.zeros(shape)
        self.rvy = np.zeros(shape)
        self.bx = np.zeros(n)
        self.by = np.zeros(n)
        self.bvx = np.zeros(n)
        self.bvy = np.zeros(n)
        own = settings.robot if learner is None else learner
        self._fwd, self._left, self._dth = arc_table(settings, own)
        # per robot (row 0 learner, row 1 opponent), flattened: index action + 7 * robot
        tables = [arc_table(settings, settings.opponent_robot())] if n_robots == 2 else []
        self._arcs = tuple(
            np.concatenate([own, *[t[k] for t in tables]])
            for k, own in enumerate((self._fwd, self._left, self._dth))
        )
        self._row = np.arange(n_robots, dtype=np.int64) * len(ACTIONS)
        f, r, b = settings.field, settings.robot, settings.ball
        self._xw, self._yw = f.length / 2, f.width / 2
        self._hl, self._hw = r.length / 2, r.width / 2
        self._mouth = f.goal_width / 2
        self._r = b.radius
        self._col2 = (2 * r.collision_radius) ** 2
        self.rng = rng if rng is not None else np.random.default_rng(0)
        robots = [own] + ([settings.opponent_robot()] if n_robots == 2 else [])
        self._speed = np.array([x.speed for x in robots])
        self._steer = np.radians([x.steer_deg for x in robots])
        self.dynamic = r.lag > 0 or r.slip_speed > 0 or r.slip_yaw > 0
        self.sp = np.zeros(shape)
        self.dl = np.zeros(shape)
        self.slip_s = np.zeros(shape)
        self.slip_y = np.zeros(shape)

    def set_robot(
        self, idx: IntArray, robot: int, x: FloatArray, y: FloatArray, th: FloatArray
    ) -> None:
        """Place robot ``robot`` of the environments ``idx`` at rest at the given poses.

        With slip on, its slip factors start the episode drawn from their
        stationary distribution.
        """
        self.rx[idx, robot] = x
        self.ry[idx, robot] = y
        self.th[idx, robot] = th
        self.rc[idx, robot] = np.cos(th)
        self.rs[idx, robot] = np.sin(th)
        self.rvx[idx, robot] = 0.0
        self.rvy[idx, robot] = 0.0
        self.sp[idx, robot] = 0.0
        self.dl[idx, robot] = 0.0
        r = self.settings.robot
        if r.slip_speed > 0:
            self.slip_s[idx, robot] = r.slip_speed * self.rng.standard_normal(np.size(x))
        if r.slip_yaw > 0:
            self.slip_y[idx, robot] = r.slip_yaw * self.rng.standard_normal(np.size(x))

    def _dynamic_arcs(self, actions: IntArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """One step's arcs with actuator lag and slip (``robot.lag``, ``robot.slip_*``)."""
        r, dt = self.settings.robot, self.settings.dt
        v = ACTIONS[actions, 0].astype(np.float64)
        phi = ACTIONS[actions, 1].astype(np.float64)
        s_cmd = v * self._speed
        d_cmd = np.sign(v) * phi * self._steer
        if r.lag > 0:
            a = math.exp(-dt / r.lag)
            w = r.lag / dt * (1 - a)  # mean over the step of the relaxing part
            s_mean = s_cmd + (self.sp - s_cmd) * w
            d_mean = d_cmd + (self.dl - d_cmd) * w
            self.sp = s_cmd + (self.sp - s_cmd) * a
            self.dl = d_cmd + (self.dl - d_cmd) * a
        else:
            s_mean, d_mean = s_cmd, d_cmd
        a = math.exp(-dt / r.slip_time)
        b = math.sqrt(1 - a * a)
        if r.slip_speed > 0:
            self.slip_s = a * self.slip_s + b * r.slip_speed * self.rng.standard_normal(v.shape)
        if r.slip_yaw > 0:
            self.slip_y = a * self.slip_y + b * r.slip_yaw * self.rng.standard_normal(v.shape)
        speed = s_mean * (1 + self.slip_s)
        omega = 2 * speed * np.tan(d_mean) / r.wheelbase * (1 + self.slip_y)
        dth = omega * dt
        turning = np.abs(omega) > 1e-12
        w_ = np.where(turning, omega, 1.0)
        fwd = np.where(turning, speed / w_ * np.sin(dth), speed * dt)
        left = np.where(turning, speed / w_ * (1 - np.cos(dth)), 0.0)
        return fwd, left, dth

    def set_ball(
        self, idx: IntArray, x: FloatArray, y: FloatArray, vx: FloatArray, vy: FloatArray
    ) -> None:
        """Set the ball's position and velocity in the environments ``idx``."""
        self.bx[idx] = x
        self.by[idx] = y
        self.bvx[idx] = vx
        self.bvy[idx] = vy

    def move_robots(self, actions: IntArray) -> BoolArray:
        """Drive every robot one step with its action.

        Parameters
        ----------
        actions : ndarray of int, shape (B, R)

        Returns
        -------
        ndarray of bool, shape (B,)
            Whether the robots collided (and so stayed where they were).
        """
        if self.dynamic:
            fwd, left, dth = self._dynamic_arcs(actions)
        else:
            idx = actions + self._row
            fwd = self._arcs[0][idx]
            left = self._arcs[1][idx]
            dth = self._arcs[2][idx]
        c, s = self.rc, self.rs
        nth = self.th + dth
        nc = np.cos(nth)
        ns = np.sin(nth)
        anc, ans = np.abs(nc), np.abs(ns)
        ex = self._xw - (self._hl * anc + self._hw * ans)
        ey = self._yw - (self._hl * ans + self._hw * anc)
        nx = np.clip(self.rx + c * fwd - s * left, -ex, ex)
        ny = np.clip(self.ry + s * fwd + c * left, -ey, ey)
        if self.n_robots == 2:
            if self.settings.robot.collision_rule == "cancel-both":
                d2 = (nx[:, 0] - nx[:, 1]) ** 2 + (ny[:, 0] - ny[:, 1]) ** 2
                collided = d2 < self._col2
                if collided.any():
                    keep = collided[:, None]
                    nx = np.where(keep, self.rx, nx)
                    ny = np.where(keep, self.ry, ny)
                    nth = np.where(keep, self.th, nth)
                    nc = np.where(keep, c, nc)
                    ns = np.where(keep, s, ns)
            else:
                collided = self._cancel_approach(nx, ny, nth, nc, ns, ex, ey)
        else:
            collided = np.zeros(self.n, dtype=bool)
        inv_dt = 1.0 / self.settings.dt
        self.rvx = (nx - self.rx) * inv_dt
        self.rvy = (ny - self.ry) * inv_dt
        self.rx, self.ry, self.rc, self.rs = nx, ny, nc, ns
        self.th = np.remainder(nth + math.pi, 2 * math.pi) - math.pi
        return collided

    def _cancel_approach(
        self,
        nx: FloatArray,
        ny: FloatArray,
        nth: FloatArray,
        nc: FloatArray,
        ns: FloatArray,
        ex: FloatArray,
        ey: FloatArray,
    ) -> BoolArray:
        """The ``cancel-approach`` collision rule, in place on the proposed poses.

        The learner (robot 0) is resolved against the opponent's pose before the
        step, then the opponent against the learner's resolved pose.  A robot
        whose proposed position would overlap the other keeps its turn and the
        part of its translation that does not approach the other (the
        component along the line of centres towards it is removed); if the wall
        clip then still leaves an overlap, its whole move is cancelled.  Neither
        robot's pose can overlap the other's afterwards, since neither pose
        before the step did.
        """
        collided = np.zeros(self.n, dtype=bool)
        for i in (0, 1):
            j = 1 - i
            ox, oy = (self.rx[:, j], self.ry[:, j]) if i == 0 else (nx[:, j], ny[:, j])
            hit = (nx[:, i] - ox) ** 2 + (ny[:, i] - oy) ** 2 < self._col2
            if not hit.any():
                continue
            collided |= hit
            x0, y0 = self.rx[:, i], self.ry[:, i]
            gx, gy = x0 - ox, y0 - oy
            inv = 1.0 / np.maximum(np.hypot(gx, gy), 1e-12)
            gx, gy = gx * inv, gy * inv
            mx, my = nx[:, i] - x0, ny[:, i] - y0
            along = np.minimum(mx * gx + my * gy, 0.0)
            px = np.clip(x0 + mx - along * gx, -ex[:, i], ex[:, i])
            py = np.clip(y0 + my - along * gy, -ey[:, i], ey[:, i])
            still = hit & ((px - ox) ** 2 + (py - oy) ** 2 < self._col2)
            nx[:, i] = np.where(hit, np.where(still, x0, px), nx[:, i])
            ny[:, i] = np.where(hit, np.where(still, y0, py), ny[:, i])
            nth[:, i] = np.where(still, self.th[:, i], nth[:, i])
            nc[:, i] = np.where(still, self.rc[:, i], nc[:, i])
            ns[:, i] = np.where(still, self.rs[:, i], ns[:, i])
        return collided

    def roll_ball(self) -> None:
        """Move the ball one step under rolling friction (no walls, no robots)."""
        dt, a = self.settings.dt, self.settings.ball.friction
        sp = np.hypot(self.bvx, self.bvy)
        sp1 = np.maximum(sp - a * dt, 0.0)
        if a > 0:
            dist = np.where(sp1 > 0, 0.5 * (sp + sp1) * dt, sp * sp / (2 * a))
        else:
            dist = sp * dt
        moving = sp > 0
        inv = 1.0 / np.where(moving, sp, 1.0)
        step = dist * inv
        self.bx = self.bx + self.bvx * step
        self.by = self.by + self.bvy * step
        keep = np.where(moving, sp1 * inv, 0.0)
        self.bvx = self.bvx * keep
        self.bvy = self.bvy * keep

    def kick(self) -> NDArray[np.bool_]:
        """Resolve ball-robot contacts: push the ball out, reflect its velocity.

        Returns
        -------
        ndarray of bool, shape (B, R)
            Which robot touched the ball this step.
        """
        r = self._r
        dx = self.bx[:, None] - self.rx
        dy = self.by[:, None] - self.ry
        c, s = self.rc, self.rs
        lx = c * dx + s * dy
        ly = c * dy - s * dx
        ex = lx - np.clip(lx, -self._hl, self._hl)
        ey = ly - np.clip(ly, -self._hw, self._hw)
        d2 = ex * ex + ey * ey
        contact: NDArray[np.bool_] = d2 < r * r
        if not contact.any():
            return contact
        dist = np.sqrt(d2)
        inside = dist < 1e-12
        inv = 1.0 / np.where(inside, 1.0, dist)
        nlx, nly, depth = ex * inv, ey * inv, r - dist
        if inside.any():
            pen_x = self._hl - np.abs(lx)
            pen_y = self._hw - np.abs(ly)
            along_x = pen_x <= pen_y
            sx = np.where(lx >= 0, 1.0, -1.0)
            sy = np.where(ly >= 0, 1.0, -1.0)
            nlx = np.where(inside, np.where(along_x, sx, 0.0), nlx)
            nly = np.where(inside, np.where(along_x, 0.0, sy), nly)
            depth = np.where(inside, r + np.where(along_x, pen_x, pen_y), depth)
        nx = c * nlx - s * nly
        ny = s * nlx + c * nly
        vn = (self.bvx[:, None] - self.rvx) * nx + (self.bvy[:, None] - self.rvy) * ny
        e = self.settings.ball.kick_restitution
        imp = np.where(contact & (vn < 0), -(1 + e) * vn, 0.0)
        push = np.where(contact, depth, 0.0)
        self.bvx = self.bvx + (imp * nx).sum(axis=1)
        self.bvy = self.bvy + (imp * ny).sum(axis=1)
        self.bx = self.bx + (push * nx).sum(axis=1)
        self.by = self.by + (push * ny).sum(axis=1)
        return contact

    def walls(self) -> BoolArray:
        """Reflect the ball on the walls; return where it crossed the goal line.

        Returns
        -------
        ndarray of bool, shape (B,)
            The ball's centre is past ``x = length / 2`` inside the mouth: a goal.
        """
        e = self.settings.ball.wall_restitution
        xm, ym = self._xw - self._r, self._yw - self._r
        bx, by, bvx, bvy = self.bx, self.by, self.bvx, self.bvy
        mouth = np.abs(by) < self._mouth
        hi = (bx > xm) & ~mouth
        lo = bx < -xm
        if hi.any() or lo.any():
            bx = np.where(hi, 2 * xm - bx, np.where(lo, -2 * xm - bx, bx))
            bvx = np.where(hi, -e * np.abs(bvx), np.where(lo, e * np.abs(bvx), bvx))
        hi = by > ym
        lo = by < -ym
        if hi.any() or lo.any():
            by = np.where(hi, 2 * ym - by, np.where(lo, -2 * ym - by, by))
            bvy = np.where(hi, -e * np.abs(bvy), np.where(lo, e * np.abs(bvy), bvy))
        # a reflection can overshoot the opposite bound only at absurd speeds: clamp
        self.bx = np.clip(bx, -xm, np.where(np.abs(by) < self._mouth, np.inf, xm))
        self.by = np.clip(by, -ym, ym)
        self.bvx, self.bvy = bvx, bvy
        goal: BoolArray = (self.bx > self._xw) & (np.abs(self.by) < self._mouth)
        return goal

r"""Carrying the ball (and the robot's pose) through the frames the camera does not see it.

    python experiments/camera_trackers.py --seed 4 [--policy script|random] [--steps 300]

A probe of issue 14 (docs/learning-experiments.md, round 9).  Round 8 found
that a camera state for 70 % shooting must carry the ball and the goal
through unseen frames.  Two estimators from the camera and the commands:

* :class:`BallTracker`: the ball in the episode's odometry frame, the robot
  carried by its commands' arcs, the ball by rolling friction;
* :class:`WorldTracker`: the robot's pose and the ball in the field, stepped by
  the simulator's own laws and fixed by the goal's corners.

``main`` runs the scripted (or a held random) policy in the ``shoot`` task
and prints each estimator's error against the true world, split by whether
the camera sees the ball: median, 80th and 95th percentiles (m, degrees).
``experiments/true_state_learn.py --features ball_track / est`` learns on them.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from cvatool import sim
from cvatool.sim._actions import arc_table
from cvatool.sim.camera import CameraGeometry
from cvatool.sim.world import World


def columns(names: Sequence[str]) -> dict[str, int]:
    """Where :meth:`WorldTracker.measure` finds the goal's posts and the ball in a camera row."""
    cols = {k: list(names).index(f"y.goal.{k}") for k in ("xl", "xr", "ybl", "ybr")}
    return cols | {
        "ball_x": list(names).index("y.ball.xc"),
        "ball_y": list(names).index("y.ball.yc"),
    }


def wrap(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """Angles wrapped to [-pi, pi)."""
    out: NDArray[np.float64] = np.remainder(a + np.pi, 2 * np.pi) - np.pi
    return out


class BallTracker:
    """The ball in each episode's odometry frame, from the image and the commands alone.

    The frame is the robot's pose at the episode's start, carried by each
    command's arc from the kinematic table (``arc_table``: what the robot
    would do with no wall and no collision).  A frame that sees the ball
    places it on the floor through the pinhole (its centre at the ball's
    radius, the camera's height and tilt); an alpha-beta filter (Bar-Shalom,
    Li & Kirubarajan, *Estimation with Applications to Tracking*, 2001,
    sec. 6.5) updates the position and velocity from the residual to the
    prediction.  Between frames the ball rolls under the world's rolling
    friction, exactly as ``World.roll_ball`` integrates it; walls, kicks
    and the robot's own collisions are not modelled.
    """

    def __init__(
        self, n: int, settings: sim.Settings, arcs: Sequence[NDArray[np.float64]],
        alpha: float, beta: float,
    ) -> None:  # fmt: skip
        self.geom = CameraGeometry.from_settings(settings)
        c = settings.camera
        self.tilt = np.radians(c.tilt_deg)
        self.h = c.height - settings.ball.radius
        self.dt, self.friction = settings.dt, settings.ball.friction
        self.fwd, self.left, self.dth = (np.asarray(a, dtype=float) for a in arcs)
        self.alpha, self.beta = alpha, beta
        self.pose = np.zeros((n, 3))  # odometry x, y, heading
        self.ball = np.zeros((n, 4))  # x, y, vx, vy in the odometry frame
        self.known = np.zeros(n, dtype=bool)

    def forget(self, idx: NDArray[np.int64]) -> None:
        """A new episode: the odometry frame is the pose now, the ball unknown."""
        self.pose[idx] = 0.0
        self.ball[idx] = 0.0
        self.known[idx] = False

    def move(self, actions: NDArray[np.int64]) -> None:
        """One step: the commands' arcs, and the ball rolled under friction."""
        x, y, th = self.pose.T
        f, lft = self.fwd[actions], self.left[actions]
        c, s = np.cos(th), np.sin(th)
        self.pose[:, 0] = x + c * f - s * lft
        self.pose[:, 1] = y + s * f + c * lft
        self.pose[:, 2] = th + self.dth[actions]
        vx, vy = self.ball[:, 2], self.ball[:, 3]
        sp = np.hypot(vx, vy)
        sp1 = np.maximum(sp - self.friction * self.dt, 0.0)
        stop = sp * sp / (2 * self.friction) if self.friction > 0 else sp * self.dt
        dist = np.where(sp1 > 0, 0.5 * (sp + sp1) * self.dt, stop)
        inv = 1.0 / np.where(sp > 0, sp, 1.0)
        self.ball[:, 0] += vx * dist * inv
        self.ball[:, 1] += vy * dist * inv
        self.ball[:, 2:] *= (sp1 * inv)[:, None]

    def floor_point(self, xc: NDArray[np.float64], yc: NDArray[np.float64]) -> NDArray[np.float64]:
        """Ahead and left (m) of the ball's centre seen at image point ``(xc, yc)``."""
        g = self.geom
        t = (yc - g.cy) / g.fy
        ct, st = np.cos(self.tilt), np.sin(self.tilt)
        ahead = self.h * (ct + t * st) / np.maximum(t * ct - st, 1e-3)
        ahead = np.minimum(ahead, 8.0)
        zc = ahead * ct - self.h * st
        return np.stack([ahead, (g.cx - xc) / g.fx * zc], axis=1)

    def measure(
        self, idx: NDArray[np.int64], xc: NDArray[np.float64], yc: NDArray[np.float64]
    ) -> None:
        """Update environments ``idx`` with the ball's image centre (NaN: unseen)."""
        ok = np.isfinite(xc) & np.isfinite(yc)
        i = idx[ok]
        rel = self.floor_point(xc[ok], yc[ok])
        x, y, th = self.pose[i].T
        c, s = np.cos(th), np.sin(th)
        mx = x + c * rel[:, 0] - s * rel[:, 1]
        my = y + s * rel[:, 0] + c * rel[:, 1]
        new = ~self.known[i]
        rx, ry = mx - self.ball[i, 0], my - self.ball[i, 1]
        a, b = np.where(new, 1.0, self.alpha), np.where(new, 0.0, self.beta / self.dt)
        self.ball[i, 0] += a * rx
        self.ball[i, 1] += a * ry
        self.ball[i, 2] += b * rx
        self.ball[i, 3] += b * ry
        self.known[i] = True

    def relative(self, idx: NDArray[np.int64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The tracked ball's bearing (rad) and distance (m) from the robot; NaN if unknown."""
        x, y, th = self.pose[idx].T
        dx, dy = self.ball[idx, 0] - x, self.ball[idx, 1] - y
        bearing = wrap(np.arctan2(dy, dx) - th)
        dist = np.hypot(dx, dy)
        unknown = ~self.known[idx]
        return np.where(unknown, np.nan, bearing), np.where(unknown, np.nan, dist)


class WorldTracker:
    """The robot's pose and the ball in the field, from image, commands and the world's laws.

    A probe of how much a camera state with memory can hold, not a model
    that could be identified from a log: the estimate is stepped by the
    simulator's own physics (``World.move_robots``, ``roll_ball``, ``kick``,
    ``walls`` on a world of estimated states: walls, the goal's mouth and
    kicks included), and corrected by each frame.  A frame that sees the
    goal fixes the pose: its two posts' feet, placed on the floor through the
    pinhole (:meth:`_post_foot`), are two known points of the field.  A frame that sees
    the ball corrects it with :class:`BallTracker`'s alpha-beta gains.  Until
    the goal is first seen, the pose is the start's nominal one and the goal
    unknown; the ball, tracked relative to the robot, is carried over when
    the first fix moves the pose.
    """

    def __init__(
        self, n: int, settings: sim.Settings, task: str, alpha: float, beta: float,
        pose_gain: float = 1.0,
    ) -> None:  # fmt: skip
        self.world = World(n, 1, settings, settings.learner_robot(task))
        self.cam = BallTracker(n, settings, arc_table(settings), alpha, beta)
        f = settings.field
        self.gx, self.gw = f.length / 2, f.goal_width / 2
        self.h_floor = settings.camera.height
        self.post_height = f.goal_height
        self.start = (self.gx - 1.5, 0.0, 0.0)
        self.pose_gain = pose_gain
        self.located = np.zeros(n, dtype=bool)
        self.ball_known = np.zeros(n, dtype=bool)
        self.unseen_for = np.zeros(n, dtype=np.int64)  # frames since the ball was last seen

    def forget(self, idx: NDArray[np.int64]) -> None:
        """A new episode: the nominal start pose, the ball unknown."""
        w = self.world
        w.set_robot(
            idx, 0, np.full(idx.size, self.start[0]), np.zeros(idx.size), np.zeros(idx.size)
        )
        w.set_ball(idx, *(np.zeros(idx.size) for _ in range(4)))
        self.located[idx] = False
        self.ball_known[idx] = False
        self.unseen_for[idx] = 0

    def move(self, actions: NDArray[np.int64]) -> None:
        """One step of the world's laws on the estimates."""
        w = self.world
        w.move_robots(actions[:, None])
        w.roll_ball()
        w.kick()
        w.walls()

    def _post_foot(
        self, x_mean: NDArray[np.float64], y_foot: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Ahead and left (m) of a goal post's foot, from the post's mean column and foot row.

        The camera reports a post's column as the mean of its top's and its
        foot's (``camera.observe``); they differ under the tilt, as the two
        depths do.  The foot's row gives its distance on the floor, hence both
        depths, hence the lateral offset that the mean column implies.
        """
        g, c = self.cam.geom, self.cam
        t = (y_foot - g.cy) / g.fy
        ct, st = np.cos(c.tilt), np.sin(c.tilt)
        h = self.h_floor
        ahead = np.minimum(h * (ct + t * st) / np.maximum(t * ct - st, 1e-3), 8.0)
        z_foot = ahead * ct - h * st
        z_top = ahead * ct + (self.post_height - h) * st
        left = (g.cx - x_mean) * 2 / (g.fx * (1 / z_foot + 1 / z_top))
        out: NDArray[np.float64] = np.stack([ahead, left], axis=1)
        return out

    def measure(
        self, idx: NDArray[np.int64], cam: NDArray[np.float64], cols: dict[str, int]
    ) -> None:
        """Correct environments ``idx`` with their camera rows."""
        w = self.world
        goal = cam[:, [cols["xl"], cols["xr"], cols["ybl"], cols["ybr"]]]
        fix = np.isfinite(goal).all(axis=1)
        if fix.any():
            i = idx[fix]
            left = self._post_foot(goal[fix, 0], goal[fix, 2])
            right = self._post_foot(goal[fix, 1], goal[fix, 3])
            d = right - left  # the field's (0, -goal width) seen in the robot's frame
            th = wrap(-np.pi / 2 - np.arctan2(d[:, 1], d[:, 0]))
            c, s = np.cos(th), np.sin(th)
            x = self.gx - (c * left[:, 0] - s * left[:, 1])
            y = self.gw - (s * left[:, 0] + c * left[:, 1])
            # the ball keeps its place relative to the robot across the fix
            ox, oy, oc, os_ = w.rx[i, 0], w.ry[i, 0], w.rc[i, 0], w.rs[i, 0]
            dx, dy = w.bx[i] - ox, w.by[i] - oy
            ra, rl = oc * dx + os_ * dy, -os_ * dx + oc * dy
            va, vl = oc * w.bvx[i] + os_ * w.bvy[i], -os_ * w.bvx[i] + oc * w.bvy[i]
            # a located robot blends the fix into the prediction (its own motion
            # is predicted closely, a fix is a few centimetres off)
            g = np.where(self.located[i], self.pose_gain, 1.0)
            x, y = ox + g * (x - ox), oy + g * (y - oy)
            th = wrap(w.th[i, 0] + g * wrap(th - w.th[i, 0]))
            c, s = np.cos(th), np.sin(th)
            w.set_robot(i, 0, x, y, th)
            w.set_ball(
                i, x + c * ra - s * rl, y + s * ra + c * rl, c * va - s * vl, s * va + c * vl
            )
            self.located[i] = True
        xb, yb = cam[:, cols["ball_x"]], cam[:, cols["ball_y"]]
        ok = np.isfinite(xb) & np.isfinite(yb)
        self.unseen_for[idx] = np.where(ok, 0, self.unseen_for[idx] + 1)
        if ok.any():
            i = idx[ok]
            rel = self.cam.floor_point(xb[ok], yb[ok])
            c, s = w.rc[i, 0], w.rs[i, 0]
            mx = w.rx[i, 0] + c * rel[:, 0] - s * rel[:, 1]
            my = w.ry[i, 0] + s * rel[:, 0] + c * rel[:, 1]
            new = ~self.ball_known[i]
            rx, ry = mx - w.bx[i], my - w.by[i]
            a = np.where(new, 1.0, self.cam.alpha)
            b = np.where(new, 0.0, self.cam.beta / self.cam.dt)
            w.bx[i] += a * rx
            w.by[i] += a * ry
            w.bvx[i] += b * rx
            w.bvy[i] += b * ry
            self.ball_known[i] = True


def _percentiles(x: NDArray[np.float64]) -> list[float]:
    return [round(float(v), 3) for v in np.percentile(x, [50, 80, 95])] if x.size else []


def main() -> None:
    """Both estimators' errors against the true world, one JSON line."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=4)
    ap.add_argument("--policy", choices=["script", "random"], default="script")
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--envs", type=int, default=200)
    ap.add_argument("--alpha", type=float, default=0.8)
    ap.add_argument("--beta", type=float, default=0.5)
    ap.add_argument("--pose-gain", type=float, default=1.0)
    args = ap.parse_args()
    n = args.envs
    env = sim.VecSoccerEnv(n, task="shoot", seed=args.seed)
    s, names = env.settings, env.feature_names
    cols = columns(names)
    odo = BallTracker(n, s, arc_table(s, s.learner_robot("shoot")), args.alpha, args.beta)
    est = WorldTracker(n, s, "shoot", args.alpha, args.beta, args.pose_gain)
    every = np.arange(n)
    obs, _ = env.reset()
    for t in (odo, est):
        t.forget(every)
    odo.measure(every, obs[:, cols["ball_x"]], obs[:, cols["ball_y"]])
    est.measure(every, obs, cols)
    w, e = env._core.world, est.world
    start = np.column_stack([w.rx[:, 0], w.ry[:, 0], w.th[:, 0]])
    rng = np.random.default_rng(args.seed)
    held = rng.integers(0, 7, n)
    err: dict[str, list[NDArray[np.float64]]] = {}
    for step in range(args.steps):
        if args.policy == "script":
            a = sim.scripted_policy(obs)
        else:
            held = rng.integers(0, 7, n) if step % 5 == 0 else held
            a = held
        odo.move(a)
        est.move(a)
        obs, _, term, trunc, _ = env.step(a)
        live = ~(term | trunc)  # an ended episode's row is already the next one's
        odo.measure(every, obs[:, cols["ball_x"]], obs[:, cols["ball_y"]])
        est.measure(every, obs, cols)
        seen = np.isfinite(obs[:, cols["ball_x"]])
        c, sn = np.cos(start[:, 2]), np.sin(start[:, 2])
        dx, dy = w.bx - start[:, 0], w.by - start[:, 1]
        odo_err = np.hypot(
            odo.ball[:, 0] - (c * dx + sn * dy), odo.ball[:, 1] - (-sn * dx + c * dy)
        )
        est_err = np.hypot(e.bx - w.bx, e.by - w.by)
        rows = {
            "pose_m": (np.hypot(e.rx[:, 0] - w.rx[:, 0], e.ry[:, 0] - w.ry[:, 0]), est.located),
            "heading_deg": (np.degrees(np.abs(wrap(e.th[:, 0] - w.th[:, 0]))), est.located),
            "odo_ball_seen_m": (odo_err, odo.known & seen),
            "odo_ball_unseen_m": (odo_err, odo.known & ~seen),
            "est_ball_seen_m": (est_err, est.ball_known & seen),
            "est_ball_unseen_m": (est_err, est.ball_known & ~seen),
        }
        for name, (x, ok) in rows.items():
            err.setdefault(name, []).append(x[live & ok])
        ended = np.nonzero(~live)[0]
        for t in (odo, est):
            t.forget(ended)
        odo.measure(ended, obs[ended, cols["ball_x"]], obs[ended, cols["ball_y"]])
        est.measure(ended, obs[ended], cols)
        start[ended] = np.column_stack([w.rx[ended, 0], w.ry[ended, 0], w.th[ended, 0]])
    out = {"seed": args.seed, "policy": args.policy, "percentiles": [50, 80, 95]}
    out |= {k: _percentiles(np.concatenate(v)) for k, v in err.items()}
    print(json.dumps(out))


if __name__ == "__main__":
    main()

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


def to_field(
    x: NDArray[np.float64], y: NDArray[np.float64], c: NDArray[np.float64],
    s: NDArray[np.float64], rel: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:  # fmt: skip
    """Points ``rel`` (ahead, left) of robots at ``x, y`` heading ``(c, s)``, in their frame."""
    return x + c * rel[:, 0] - s * rel[:, 1], y + s * rel[:, 0] + c * rel[:, 1]


def correct_ball(
    world: World, i: NDArray[np.int64], mx: NDArray[np.float64], my: NDArray[np.float64],
    new: NDArray[np.bool_], alpha: float, beta: float,
) -> None:  # fmt: skip
    """The alpha-beta update of ``world``'s ball in environments ``i`` by a measured place.

    Bar-Shalom, Li & Kirubarajan, *Estimation with Applications to
    Tracking*, 2001, sec. 6.5: the position moves by ``alpha`` times the
    residual to the prediction, the velocity by ``beta / dt`` times it.  A
    ball seen for the first time (``new``) is placed where it is seen, at rest.
    """
    rx, ry = mx - world.bx[i], my - world.by[i]
    a = np.where(new, 1.0, alpha)
    b = np.where(new, 0.0, beta / world.settings.dt)
    world.bx[i] += a * rx
    world.by[i] += a * ry
    world.bvx[i] += b * rx
    world.bvy[i] += b * ry


class FloorCamera:
    """Where an image point lies around the robot, for a point at a known height.

    The inverse of ``camera.project`` for a point at height ``z``: the row
    gives the distance ahead on the plane at that height (the camera at
    ``camera.height``, tilted by ``camera.tilt_deg``), the column then the
    offset to the left at that depth.
    """

    def __init__(self, settings: sim.Settings) -> None:
        self.geom = CameraGeometry.from_settings(settings)
        tilt = np.radians(settings.camera.tilt_deg)
        self.ct, self.st = np.cos(tilt), np.sin(tilt)
        self.cam_z = settings.camera.height

    def _ahead(
        self, yc: NDArray[np.float64], h: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Distance ahead and depth along the optical axis of row ``yc``, ``h`` below the camera."""
        g, ct, st = self.geom, self.ct, self.st
        t = (yc - g.cy) / g.fy
        ahead = h * (ct + t * st) / np.maximum(t * ct - st, 1e-3)
        ahead = np.minimum(ahead, 8.0)
        return ahead, ahead * ct - h * st

    def point(
        self, xc: NDArray[np.float64], yc: NDArray[np.float64], z: float
    ) -> NDArray[np.float64]:
        """Ahead and left (m) of a point at height ``z`` seen at image point ``(xc, yc)``."""
        g = self.geom
        ahead, depth = self._ahead(yc, self.cam_z - z)
        return np.stack([ahead, (g.cx - xc) / g.fx * depth], axis=1)

    def post_foot(
        self, x_mean: NDArray[np.float64], y_foot: NDArray[np.float64], top: float
    ) -> NDArray[np.float64]:
        """Ahead and left (m) of a post's foot, from its mean column and foot row (top at ``top``).

        The camera reports a post's column as the mean of its top's and its
        foot's (``camera.observe``); they differ under the tilt, as the two
        depths do.  The foot's row gives its distance on the floor, hence both
        depths, hence the lateral offset that the mean column implies.
        """
        g = self.geom
        ahead, z_foot = self._ahead(y_foot, self.cam_z)
        z_top = ahead * self.ct + (top - self.cam_z) * self.st
        left = (g.cx - x_mean) * 2 / (g.fx * (1 / z_foot + 1 / z_top))
        out: NDArray[np.float64] = np.stack([ahead, left], axis=1)
        return out


class BallTracker:
    """The ball in each episode's odometry frame, from the image and the commands alone.

    The frame is the robot's pose at the episode's start, carried by each
    command's arc from the kinematic table (``arc_table``: what the robot
    would do with no wall and no collision).  A frame that sees the ball
    places it on the floor through the pinhole (:class:`FloorCamera`, its
    centre at the ball's radius) and corrects it (:func:`correct_ball`).
    Between frames the ball rolls under the world's rolling friction
    (``World.roll_ball`` on a world that holds only the ball); walls, kicks
    and the robot's own collisions are not modelled.
    """

    def __init__(
        self, n: int, settings: sim.Settings, arcs: Sequence[NDArray[np.float64]],
        alpha: float, beta: float,
    ) -> None:  # fmt: skip
        self.camera = FloorCamera(settings)
        self.radius = settings.ball.radius
        self.fwd, self.left, self.dth = (np.asarray(a, dtype=float) for a in arcs)
        self.alpha, self.beta = alpha, beta
        self.pose = np.zeros((n, 3))  # odometry x, y, heading
        self.world = World(n, 1, settings)  # its ball, in the odometry frame
        self.known = np.zeros(n, dtype=bool)

    def forget(self, idx: NDArray[np.int64]) -> None:
        """A new episode: the odometry frame is the pose now, the ball unknown."""
        self.pose[idx] = 0.0
        self.world.set_ball(idx, *(np.zeros(idx.size) for _ in range(4)))
        self.known[idx] = False

    def move(self, actions: NDArray[np.int64]) -> None:
        """One step: the commands' arcs, and the ball rolled under friction."""
        x, y, th = self.pose.T
        c, s = np.cos(th), np.sin(th)
        rel = np.stack([self.fwd[actions], self.left[actions]], axis=1)
        self.pose[:, 0], self.pose[:, 1] = to_field(x, y, c, s, rel)
        self.pose[:, 2] = th + self.dth[actions]
        self.world.roll_ball()

    def measure(
        self, idx: NDArray[np.int64], xc: NDArray[np.float64], yc: NDArray[np.float64]
    ) -> None:
        """Update environments ``idx`` with the ball's image centre (NaN: unseen)."""
        ok = np.isfinite(xc) & np.isfinite(yc)
        i = idx[ok]
        x, y, th = self.pose[i].T
        rel = self.camera.point(xc[ok], yc[ok], self.radius)
        mx, my = to_field(x, y, np.cos(th), np.sin(th), rel)
        correct_ball(self.world, i, mx, my, ~self.known[i], self.alpha, self.beta)
        self.known[i] = True

    def relative(self, idx: NDArray[np.int64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The tracked ball's bearing (rad) and distance (m) from the robot; NaN if unknown."""
        x, y, th = self.pose[idx].T
        dx, dy = self.world.bx[idx] - x, self.world.by[idx] - y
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
    pinhole (:meth:`FloorCamera.post_foot`), are two known points of the
    field.  A frame that sees the ball corrects it (:func:`correct_ball`).
    Until the goal is first seen, the pose is the start's nominal one and the
    goal unknown; the ball, tracked relative to the robot, is carried over
    when the first fix moves the pose.
    """

    def __init__(
        self, n: int, settings: sim.Settings, task: str, alpha: float, beta: float,
        pose_gain: float = 1.0,
    ) -> None:  # fmt: skip
        self.world = World(n, 1, settings, settings.learner_robot(task))
        self.camera = FloorCamera(settings)
        self.alpha, self.beta, self.radius = alpha, beta, settings.ball.radius
        f = settings.field
        self.gx, self.gw, self.post_height = f.length / 2, f.goal_width / 2, f.goal_height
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

    def measure(
        self, idx: NDArray[np.int64], cam: NDArray[np.float64], cols: dict[str, int]
    ) -> None:
        """Correct environments ``idx`` with their camera rows."""
        w = self.world
        goal = cam[:, [cols["xl"], cols["xr"], cols["ybl"], cols["ybr"]]]
        fix = np.isfinite(goal).all(axis=1)
        if fix.any():
            i = idx[fix]
            left = self.camera.post_foot(goal[fix, 0], goal[fix, 2], self.post_height)
            right = self.camera.post_foot(goal[fix, 1], goal[fix, 3], self.post_height)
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
            rel = self.camera.point(xb[ok], yb[ok], self.radius)
            mx, my = to_field(w.rx[i, 0], w.ry[i, 0], w.rc[i, 0], w.rs[i, 0], rel)
            correct_ball(w, i, mx, my, ~self.ball_known[i], self.alpha, self.beta)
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
        going = np.nonzero(live)[0]
        odo.measure(going, obs[going, cols["ball_x"]], obs[going, cols["ball_y"]])
        est.measure(going, obs[going], cols)
        seen = np.isfinite(obs[:, cols["ball_x"]])
        c, sn = np.cos(start[:, 2]), np.sin(start[:, 2])
        dx, dy = w.bx - start[:, 0], w.by - start[:, 1]
        o = odo.world
        odo_err = np.hypot(o.bx - (c * dx + sn * dy), o.by - (-sn * dx + c * dy))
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

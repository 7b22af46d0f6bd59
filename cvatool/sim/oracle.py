"""The oracle: a planner on the true world state, the ceiling of a task (not a learner).

``--policy oracle`` in ``cvatool sim`` and ``cvatool evaluate``.  It reads the
world's true state (poses, ball position and velocity), never the camera, so
what it scores is what a policy *could* score in the task, the mark a
learner on camera features is compared with.

At a decision (every ``hold`` ticks, and at an episode's start) it searches
every sequence of ``depth`` actions of the 7, each held ``hold`` ticks (7^2 =
49 sequences by default), simulating each with a copy of the world's own
physics (:class:`~cvatool.sim.world.World`: robot arcs and collisions, ball
friction, walls and kicks, the partner's fixed strategy).  A sequence scores
``gamma^k`` if the task succeeds at tick ``k`` (the goal; the pass hitting the
partner), ``collision_reward * gamma^k`` on a collision in ``pass``, and else
``gamma^T`` times a cost-to-go estimate of its final state:

* the ball's path from there, alone, with friction and walls
  (:func:`predict_ball`): ``gamma^j`` if it rolls into the goal at tick ``j``;
* else the ticks to get behind the ball's resting point ``B`` facing the aim
  point (the goal's mouth, or the partner), read from a value-iteration table
  of the robot's 7 actions held ``vi_hold`` ticks in the ball's frame
  (:func:`kick_pose_costs`, computed once per settings), plus the ticks to
  push the ball from ``B`` to the aim at the robot's speed.

The first action of the best sequence is then held ``hold`` ticks.
"""

from __future__ import annotations

import functools
import json
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .agents import Opponent
from .settings import RobotSettings, Settings
from .world import ACTIONS, STOP, World, arc_table

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

UNREACHABLE = 1000.0
"""Cost (ticks) of a pose the table cannot bring behind the ball."""


def predict_ball(
    settings: Settings, bx: FloatArray, by: FloatArray, bvx: FloatArray, bvy: FloatArray, ticks: int
) -> tuple[FloatArray, FloatArray, IntArray]:
    """The ball's path alone (friction and walls, no robot), as the simulator moves it.

    Parameters
    ----------
    settings : Settings
    bx, by, bvx, bvy : ndarray, shape (B,)
        Position (m) and velocity (m/s) now.
    ticks : int
        Steps of ``dt`` to predict.

    Returns
    -------
    x, y : ndarray, shape (ticks, B)
        Position after each step (a ball that scored stays where it crossed the line).
    goal_tick : ndarray of int, shape (B,)
        First step (1-based) at which it is in the goal; 0 if it does not get there.
    """
    n = np.size(bx)
    w = World(n, 1, settings)
    w.set_ball(
        np.arange(n),
        np.asarray(bx, float),
        np.asarray(by, float),
        np.asarray(bvx, float),
        np.asarray(bvy, float),
    )
    xs, ys = np.empty((ticks, n)), np.empty((ticks, n))
    goal_tick = np.zeros(n, dtype=np.int64)
    for t in range(ticks):
        w.roll_ball()
        goal = w.walls() & (goal_tick == 0)
        goal_tick[goal] = t + 1
        scored = goal_tick > 0
        if scored.any():  # frozen in the goal
            w.bvx[scored] = 0.0
            w.bvy[scored] = 0.0
        xs[t], ys[t] = w.bx, w.by
    return xs, ys, goal_tick


class PoseCosts:
    """Ticks to bring the robot behind a ball at the origin, facing +x (a value-iteration table).

    Attributes
    ----------
    cost : ndarray, shape (nx, nx, n_heading)
        Ticks from the pose (x, y, heading) on the grid; :data:`UNREACHABLE` where
        the table found no way (or the body overlaps the ball).
    step : float
        Grid spacing (m); the grid spans ``-extent..extent`` in x and y.
    """

    def __init__(self, cost: FloatArray, step: float, extent: float, speed_per_tick: float) -> None:
        self.cost = cost
        self.step = step
        self.extent = extent
        self.speed_per_tick = speed_per_tick

    def lookup(self, x: FloatArray, y: FloatArray, th: FloatArray) -> FloatArray:
        """Ticks from poses in the ball's frame (trilinear; outside the grid, plus the way in)."""
        nx, n_th = self.cost.shape[0], self.cost.shape[2]
        cx = np.clip(x, -self.extent, self.extent)
        cy = np.clip(y, -self.extent, self.extent)
        outside = np.hypot(x - cx, y - cy) / max(self.speed_per_tick, 1e-9)
        fx = (cx + self.extent) / self.step
        fy = (cy + self.extent) / self.step
        ft = np.remainder(th + math.pi, 2 * math.pi) / (2 * math.pi) * n_th
        ix = np.clip(np.floor(fx).astype(np.int64), 0, nx - 2)
        iy = np.clip(np.floor(fy).astype(np.int64), 0, nx - 2)
        it = np.floor(ft).astype(np.int64) % n_th
        wx, wy, wt = fx - ix, fy - iy, ft - np.floor(ft)
        it1 = (it + 1) % n_th
        c = self.cost
        out = np.zeros(np.shape(x))
        for dx_, ax in ((0, 1 - wx), (1, wx)):
            for dy_, ay in ((0, 1 - wy), (1, wy)):
                for jt, at in ((it, 1 - wt), (it1, wt)):
                    out += ax * ay * at * c[ix + dx_, iy + dy_, jt]
        res: FloatArray = out + outside
        return res


def _held_arcs(
    settings: Settings, robot: RobotSettings, hold: int
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Body-frame displacement (ahead, left, turn) of each action held ``hold`` ticks."""
    fwd, left, dth = arc_table(settings, robot)
    px = np.zeros(len(ACTIONS))
    py = np.zeros(len(ACTIONS))
    h = np.zeros(len(ACTIONS))
    for _ in range(hold):
        px += np.cos(h) * fwd - np.sin(h) * left
        py += np.sin(h) * fwd + np.cos(h) * left
        h += dth
    return px, py, h


@functools.lru_cache(maxsize=8)
def _kick_pose_costs(
    settings_json: str, hold: int, step: float, extent: float, n_heading: int
) -> PoseCosts:
    s = Settings.from_dict(json.loads(settings_json))
    r = s.robot
    grid = np.arange(-extent, extent + step / 2, step)
    nx = grid.size
    ths = np.arange(n_heading) * (2 * math.pi / n_heading) - math.pi
    X, Y, T = np.meshgrid(grid, grid, ths, indexing="ij")
    hl, hw, rb = r.length / 2, r.width / 2, s.ball.radius
    # the body overlapping the ball (it would kick it): not a pose to pass through
    c, sn = np.cos(T), np.sin(T)
    lx = -(c * X + sn * Y)
    ly = -(c * Y - sn * X)
    ex = lx - np.clip(lx, -hl, hl)
    ey = ly - np.clip(ly, -hw, hw)
    blocked = ex * ex + ey * ey < (rb + 0.02) ** 2
    # the kick pose: behind the ball, its front face on the ball's line, facing +x
    target = (
        (X <= -(hl + rb) + 0.01)
        & (X >= -(hl + rb) - 0.3)
        & (np.abs(Y) <= 0.06)
        & (np.abs(T) <= math.radians(360 / n_heading) * 1.01)
    )
    px, py, dh = _held_arcs(s, r, hold)
    flat = np.arange(X.size).reshape(X.shape)
    succ = np.empty((len(ACTIONS), X.size), dtype=np.int64)
    for a in range(len(ACTIONS)):
        x2 = X + c * px[a] - sn * py[a]
        y2 = Y + sn * px[a] + c * py[a]
        t2 = T + dh[a]
        ix = np.clip(np.rint((x2 + extent) / step).astype(np.int64), 0, nx - 1)
        iy = np.clip(np.rint((y2 + extent) / step).astype(np.int64), 0, nx - 1)
        it = np.rint(np.remainder(t2 + math.pi, 2 * math.pi) / (2 * math.pi) * n_heading)
        succ[a] = flat[ix, iy, it.astype(np.int64) % n_heading].ravel()
    cost = np.full(X.size, np.inf)
    cost[target.ravel()] = 0.0
    free = ~(blocked.ravel() | target.ravel())
    for _ in range(4 * nx):
        best = np.min(cost[succ], axis=0) + hold
        new = np.where(free, np.minimum(cost, best), cost)
        if np.array_equal(new, cost):
            break
        cost = new
    cost = np.where(np.isfinite(cost), cost, UNREACHABLE).reshape(X.shape)
    return PoseCosts(cost, step, extent, r.speed * s.dt)


def kick_pose_costs(
    settings: Settings, hold: int = 3, step: float = 0.05, extent: float = 3.0, n_heading: int = 40
) -> PoseCosts:
    """The value-iteration table of :class:`PoseCosts` for the task gait of ``settings``.

    Value iteration of ``cost(p) = min_a [hold + cost(p'(p, a))]`` over the 7
    actions, each held ``hold`` ticks (``p'`` the exact arc of the robot's
    kinematics, rounded to the grid), with ``cost = 0`` on the kick pose
    (behind the ball, its front within 0.3 m of it, on its line, facing +x)
    and the poses where the body overlaps the ball excluded.  Cached per settings.
    """
    return _kick_pose_costs(settings.to_json(), hold, step, extent, n_heading)


ROLLOUT_STRATEGY = {
    "chaser": "chaser",
    "stationary": "stationary",
    "forward-left": "forward-left",
    "forward-right": "forward-right",
}
"""The partner's strategy in the rollouts; others (random, policy:PATH) are taken as stationary."""


class OraclePolicy:
    """The planner of this module over a batch of environments (a ``BatchPolicy``).

    Parameters
    ----------
    env : VecSoccerEnv or SoccerEnv
        The environments it drives; it reads their true state at each decision.
    hold : int
        Ticks an action is held between decisions (and in the search).
    depth : int
        Actions per searched sequence.
    gamma : float
        Discount per tick of the search's scores.
    horizon : int
        Ticks of the ball's predicted path after a sequence.
    """

    name = "oracle"

    def __init__(
        self, env: object, *, hold: int = 4, depth: int = 2, gamma: float = 0.99, horizon: int = 60
    ) -> None:
        core: Any = getattr(env, "_core", env)
        self.core = core
        self.task = str(core.task)
        self.settings: Settings = core.settings
        self.hold, self.depth, self.gamma, self.horizon = hold, depth, gamma, horizon
        self.robot = self.settings.learner_robot(self.task)
        self.table = kick_pose_costs(self.settings)
        self.step_len = self.robot.speed * self.settings.dt
        grids = np.meshgrid(*[np.arange(len(ACTIONS))] * depth, indexing="ij")
        self.seqs = np.stack([g.ravel() for g in grids], axis=1)  # (K, depth)
        opp = getattr(core, "opponent_name", "none")
        self.rollout_opponent = ROLLOUT_STRATEGY.get(opp, "stationary") if opp != "none" else None
        self.plans_ = 0

    def reset(self, obs: FloatArray, feature_names: Sequence[str]) -> IntArray:
        """Plan for every environment; return the first actions."""
        n = obs.shape[0]
        self.action = np.full(n, STOP, dtype=np.int64)
        self.left = np.zeros(n, dtype=np.int64)
        self._plan(np.arange(n))
        return self.action.copy()

    def step(self, obs: FloatArray, ended: BoolArray, final_obs: FloatArray | None) -> IntArray:
        """Hold, or plan again where the hold ran out or a new episode started."""
        self.left -= 1
        need = (self.left <= 0) | np.asarray(ended, dtype=bool)
        if need.any():
            self._plan(np.flatnonzero(need))
        return self.action.copy()

    def _rollout_world(self, idx: IntArray, k: int) -> World:
        src = self.core.world
        w = World(idx.size * k, src.n_robots, self.settings, self.robot)
        rep = np.repeat(idx, k)
        for name in ("rx", "ry", "th", "rc", "rs", "rvx", "rvy", "sp", "dl", "slip_s", "slip_y"):
            setattr(w, name, getattr(src, name)[rep].copy())
        for name in ("bx", "by", "bvx", "bvy"):
            setattr(w, name, getattr(src, name)[rep].copy())
        return w

    def _plan(self, idx: IntArray) -> None:
        k = self.seqs.shape[0]
        w = self._rollout_world(idx, k)
        n = w.n
        seqs = np.tile(self.seqs, (idx.size, 1))
        opp = (
            Opponent(
                self.rollout_opponent,
                n,
                w,
                np.random.default_rng(0),
                deadband_deg=self.settings.opponent.chaser_deadband_deg,
            )
            if self.rollout_opponent is not None
            else None
        )
        last = np.repeat(np.asarray(self.core.last_touch)[idx], k)
        value = np.zeros(n)
        alive = np.ones(n, dtype=bool)
        p = self.settings.passing
        tick = 0
        for d in range(self.depth):
            for _ in range(self.hold):
                tick += 1
                g = self.gamma**tick
                acts = seqs[:, d][:, None]
                if opp is not None:
                    acts = np.concatenate([acts, opp.act(None)[:, None]], axis=1)
                collision = w.move_robots(acts)
                w.roll_ball()
                touched = w.kick()
                goal = w.walls()
                if self.task == "shoot":
                    value += np.where(alive & goal, g, 0.0)
                    alive &= ~goal
                else:
                    hit = (
                        touched[:, 1] & (last == 0) if w.n_robots == 2 else np.zeros(n, dtype=bool)
                    )
                    r = np.where(collision, p.collision_reward, np.where(hit, p.hit_reward, 0.0))
                    value += np.where(alive, r * g, 0.0)
                    alive &= ~(collision | hit)
                    if w.n_robots == 2:
                        last = np.where(touched[:, 0], 0, np.where(touched[:, 1], 1, last))
        if alive.any():
            value[alive] += self.gamma**tick * self._leaf(w, last, alive)
        best = np.argmax(value.reshape(idx.size, k), axis=1)
        self.action[idx] = self.seqs[best, 0]
        self.left[idx] = self.hold
        self.plans_ += int(idx.size)

    def _leaf(self, w: World, last: IntArray, sel: BoolArray) -> FloatArray:
        """Estimated value of the rollouts' final states ``sel``."""
        s = self.settings
        xs, ys, goal_tick = predict_ball(
            s, w.bx[sel], w.by[sel], w.bvx[sel], w.bvy[sel], self.horizon
        )
        bx, by = xs[-1], ys[-1]
        rx, ry, rth = w.rx[sel, 0], w.ry[sel, 0], w.th[sel, 0]
        if self.task == "shoot":
            rolled = np.where(goal_tick > 0, self.gamma ** goal_tick.astype(float), 0.0)
            gx = s.field.length / 2 + 0.2
            mouth = max(s.field.goal_width / 2 - s.ball.radius - 0.05, 0.0)
            aims: list[tuple[FloatArray | float, FloatArray | float, FloatArray | float]] = [
                (gx, np.clip(by, -mouth, mouth), 0.0),
                (gx, -mouth, 0.0),
                (gx, 0.0, 0.0),
                (gx, mouth, 0.0),
                # along a side wall to the end wall, then along that into the mouth
                (gx, by, np.maximum(np.abs(by) - mouth, 0.0) / self.step_len),
            ]
        else:
            rolled = np.zeros(bx.shape)
            aims = [(w.rx[sel, 1], w.ry[sel, 1], 0.0)]
        ticks = np.full(bx.shape, np.inf)
        for ax, ay, extra in aims:
            ticks = np.minimum(ticks, self._to_aim(bx, by, ax, ay, rx, ry, rth) + extra)
        if self.task == "pass":
            touched_last = last[sel] == 0
            partner = np.hypot(w.rx[sel, 1] - w.bx[sel], w.ry[sel, 1] - w.by[sel])
            ticks = np.where(touched_last, partner / self.step_len, ticks)
        placed: FloatArray = np.maximum(rolled, self.gamma**ticks)
        return placed

    def _to_aim(
        self,
        bx: FloatArray,
        by: FloatArray,
        ax: FloatArray | float,
        ay: FloatArray | float,
        rx: FloatArray,
        ry: FloatArray,
        rth: FloatArray,
    ) -> FloatArray:
        """Ticks to get behind the ball at (bx, by) facing (ax, ay), then push it there.

        A kick pose that the walls keep the robot from costs :data:`UNREACHABLE` more.
        """
        s = self.settings
        ux, uy = ax - bx, ay - by
        dist = np.maximum(np.hypot(ux, uy), 1e-9)
        ux, uy = ux / dist, uy / dist
        # the learner's pose in the frame of the ball's rest point, x towards the aim
        fx, fy = ux * (rx - bx) + uy * (ry - by), ux * (ry - by) - uy * (rx - bx)
        ticks = self.table.lookup(fx, fy, rth - np.arctan2(uy, ux)) + dist / self.step_len
        r = self.robot
        back = r.length / 2 + s.ball.radius + 0.02
        px, py = bx - back * ux, by - back * uy
        ex = s.field.length / 2 - (r.length / 2 * np.abs(ux) + r.width / 2 * np.abs(uy))
        ey = s.field.width / 2 - (r.length / 2 * np.abs(uy) + r.width / 2 * np.abs(ux))
        walled = (np.abs(px) > ex) | (np.abs(py) > ey)
        out: FloatArray = ticks + np.where(walled, UNREACHABLE, 0.0)
        return out

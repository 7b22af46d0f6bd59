r"""The default online learner on a state of the true geometry (issue 14: learner or state?).

    python experiments/true_state_learn.py --task shoot --features ball,goal,align \\
        --cells 5 8 --seed 1 [--episodes 20000]

A probe of issue 14 (docs/learning-experiments.md, round 8).  Round 7 copied
the oracle in states of the true geometry and found that no copy passes 9 %
without the ball's velocity; a copy is not a learner, though, and meets
states the oracle never led to.  Here the learner is the library's own
(``cvatool.rl.learn.online_learner`` with ``LearnConfig()``: the holds, the
exploration, planning every 1000 episodes and the final fixed point), fed
the quantized true geometry instead of the camera's CVA state.  The
features are ``experiments/true_state_clone.py``'s (``ball``: bearing and
distance; ``goal``: the goal's bearing; ``align``: the angle at the ball
between the learner and the goal; ``speed``: the sign of the ball's speed
towards the learner; ``vel``: its direction in sectors and speed in 3).
Bearings are cut into ``--cells`` sectors, the distance at ``--dist-edges``.
Beside them, features between the true geometry and the camera (the goal
or the ball known only while in view; the goal carried out of view by a
gyro, or by the image and the commands alone), and the ball carried out
of view by the commands alone or by the world's own laws (round 9): see
:class:`TrueStateEnv`.

The state enters as extra observation columns (``y.true.*``, integer
labels, through the library's ``DiscreteEncoder``); the camera's columns
stay first, so the script and every other consumer of the observation see
what they always do.  An ended episode's last state is computed before the
reset, as ``info["final_obs"]`` is.  The table is evaluated on 1000 episodes
(seed + 1000, 250 environments) with the same holds and fallback as
``cvatool evaluate``.  One JSON line per setting.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
import time
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cvatool import sim
from cvatool.rl.config import LearnConfig
from cvatool.rl.evaluate import evaluate_policy, table_policy
from cvatool.rl.learn import online_learner
from cvatool.rl.states import DiscreteEncoder
from cvatool.sim._actions import arc_table, check_actions


def _sibling(name: str) -> Any:
    """The script ``name``.py beside this file, as a module."""
    path = Path(__file__).resolve().with_name(f"{name}.py")
    spec = importlib.util.spec_from_file_location(f"_{name}", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault(spec.name, module)
    spec.loader.exec_module(module)
    return module


CLONE = _sibling("true_state_clone")  # the features are its own
TRACKERS = _sibling("camera_trackers")


TRACKED = (
    "goal_seen",
    "goal_odo",
    "goal_cam",
    "ball_cam",
    "ball_seen",
    "ball_track",
    "est",
    "est_ball",
    "est_age",
)
"""Features between the true geometry and the camera (beside ``FEATURES``)."""


class TrueStateEnv(sim.VecSoccerEnv):
    """The batched simulator, its observation extended with the quantized true geometry.

    Beside ``true_state_clone.FEATURES``, two goal features stand between the
    true geometry and the camera (both the goal centre's true bearing, cut
    into ``cells`` sectors, with one more cell for "unknown"):

    * ``goal_seen``: known only in the frames where the camera sees the goal
      (its ``y.goal.xl`` is not NaN);
    * ``goal_odo``: as ``goal_seen``, and while out of view the bearing last
      seen, turned by the robot's own change of heading since (a perfect
      gyro; the translation since is ignored); unknown until first seen.

    and two from the camera and the robot's own commands alone:

    * ``goal_cam``: as ``goal_odo``, the bearing read from the image (the
      goal's centre column through the pinhole, ``atan((W/2 - xc) / f)``)
      and the heading integrated from the commands sent, each action's turn
      by the robot's kinematic table (``cvatool.sim.world.arc_table``);
    * ``ball_cam``: the ball's image column in ``cells`` columns and its row
      in 5 bands (the current position, finer), one more cell for unseen;

    and ``ball_seen``: the true ``ball`` features, known only in the frames
    where the camera sees the ball (one more cell each for unseen).

    Two ways of carrying the ball through the frames it is unseen in, each
    cut as ``ball`` is (one more cell each while it has not been seen):

    * ``ball_track``: ``camera_trackers.BallTracker``, the commands' arcs and rolling
      friction only (no walls, no kicks, no wall clipping of the robot);
    * ``est``: ``camera_trackers.WorldTracker``, the world's own laws on estimated
      states, the pose fixed by the goal: the ball's bearing and distance
      and the goal's bearing from the estimates (``est_ball``: the ball's
      two only; ``est_age``: the frames since the ball was last seen, in 0,
      1-5 and more, beside ``est``).
    """

    def __init__(
        self,
        num_envs: int,
        *,
        task: str,
        seed: int | None,
        features: Sequence[str],
        cells: int,
        d_edges: NDArray[np.float64],
        settings: sim.Settings | None = None,
        alpha: float = 0.8,
        beta: float = 0.5,
        pose_gain: float = 1.0,
    ) -> None:
        super().__init__(num_envs, task=task, seed=seed, settings=settings)
        self.features, self.cells, self.d_edges = list(features), cells, d_edges
        self.base = [f for f in self.features if f not in TRACKED]
        self.goal_x = self.settings.field.length / 2
        self.seen_bearing = np.full(num_envs, np.nan)
        self.seen_heading = np.zeros(num_envs)
        names = self._core.feature_names
        self._seen_col = names.index("y.goal.xl")
        self._goal_cols = [names.index("y.goal.xl"), names.index("y.goal.xr")]
        self._ball_cols = [names.index("y.ball.xc"), names.index("y.ball.yc")]
        cam = self.settings.camera
        self.width_px, self.height_px = float(cam.width_px), float(cam.height_px)
        self.focal_px = self.width_px / 2 / np.tan(np.radians(cam.fov_h_deg) / 2)
        # its odometry's heading is the commands' heading since the episode began (goal_cam)
        arcs = arc_table(self.settings, self.settings.learner_robot(task))
        self.tracker = TRACKERS.BallTracker(num_envs, self.settings, arcs, alpha, beta)
        self.est = TRACKERS.WorldTracker(num_envs, self.settings, task, alpha, beta, pose_gain)
        self._est_cols = TRACKERS.columns(names)
        self._uses_est = bool({"est", "est_ball", "est_age"} & set(self.features))
        self.cam_bearing = np.full(num_envs, np.nan)
        self.cam_heading = np.zeros(num_envs)
        # the state's width, from a camera that sees nothing: no draw of the camera's noise
        blind = np.full((num_envs, len(names)), np.nan)
        width = self._codes(blind, np.arange(num_envs)).shape[1]
        self.state_columns = [f"y.true.{i}" for i in range(width)]
        self.feature_names = [*self._core.feature_names, *self.state_columns]

    def _codes(self, cam: NDArray[np.float64], idx: NDArray[np.int64]) -> NDArray[np.float64]:
        """The state of environments ``idx`` (camera rows ``cam``), updating the goal's track."""
        w = self._core.world
        g = CLONE.geometry(
            w.rx[idx, 0], w.ry[idx, 0], w.th[idx, 0], w.bx[idx], w.by[idx],
            w.bvx[idx], w.bvy[idx], self.goal_x,
        )  # fmt: skip
        cols = [CLONE.codes(g, self.base, self.cells, self.d_edges)] if self.base else []
        seen = np.isfinite(cam[:, self._seen_col])
        heading = w.th[idx, 0]
        self.seen_bearing[idx[seen]] = g["goal_bearing"][seen]
        self.seen_heading[idx[seen]] = heading[seen]
        xc = cam[:, self._goal_cols].mean(axis=1)
        self.cam_bearing[idx[seen]] = np.arctan((self.width_px / 2 - xc[seen]) / self.focal_px)
        odo_heading = self.tracker.pose[idx, 2]
        self.cam_heading[idx[seen]] = odo_heading[seen]
        sector = 2 * np.pi / self.cells
        if self._uses_est:
            self.est.measure(idx, cam, self._est_cols)
        for f in self.features:
            if f in ("est", "est_ball"):
                e = self.est.world
                ge = CLONE.geometry(
                    e.rx[idx, 0], e.ry[idx, 0], e.th[idx, 0], e.bx[idx], e.by[idx],
                    e.bvx[idx], e.bvy[idx], self.goal_x,
                )  # fmt: skip
                both = CLONE.codes(ge, ["ball", "goal"], self.cells, self.d_edges)
                cols.append(self._ball_or_unknown(both[:, :2], self.est.ball_known[idx]))
                if f == "est":
                    cols.append(np.where(self.est.located[idx], both[:, 2], self.cells)[:, None])
                continue
            if f == "est_age":  # frames since the ball was seen: 0, 1-5, more
                age = np.digitize(self.est.unseen_for[idx], [1, 6])
                cols.append(age.astype(np.int64)[:, None])
                continue
            if f == "ball_track":
                self.tracker.measure(idx, cam[:, self._ball_cols[0]], cam[:, self._ball_cols[1]])
                tb, td = self.tracker.relative(idx)
                gt = {"ball_bearing": np.nan_to_num(tb), "ball_distance": np.nan_to_num(td)}
                both = CLONE.codes(gt, ["ball"], self.cells, self.d_edges)
                cols.append(self._ball_or_unknown(both, np.isfinite(tb)))
                continue
            if f == "ball_cam":
                bx, by = cam[:, self._ball_cols].T
                ok = np.isfinite(bx) & np.isfinite(by)
                col = np.clip(
                    np.floor(np.nan_to_num(bx) / self.width_px * self.cells), 0, self.cells - 1
                )
                row = np.clip(np.floor(np.nan_to_num(by) / self.height_px * 5), 0, 4)
                cols.append(np.where(ok, col, self.cells).astype(np.int64)[:, None])
                cols.append(np.where(ok, row, 5).astype(np.int64)[:, None])
                continue
            if f == "ball_seen":
                both = CLONE.codes(g, ["ball"], self.cells, self.d_edges)
                cols.append(self._ball_or_unknown(both, np.isfinite(cam[:, self._ball_cols[0]])))
                continue
            if f == "goal_seen":
                b = np.where(seen, g["goal_bearing"], np.nan)
            elif f == "goal_odo":
                b = CLONE._wrap(self.seen_bearing[idx] - (heading - self.seen_heading[idx]))
            elif f == "goal_cam":
                turned = odo_heading - self.cam_heading[idx]
                b = CLONE._wrap(self.cam_bearing[idx] - turned)
            else:
                continue
            code = np.where(
                np.isfinite(b), np.floor((np.nan_to_num(b) + np.pi) / sector), self.cells
            )
            cols.append(code.astype(np.int64)[:, None])
        out: NDArray[np.float64] = np.hstack(cols).astype(float)
        return out

    def _ball_or_unknown(self, codes: NDArray[Any], known: NDArray[np.bool_]) -> NDArray[Any]:
        """The ball's bearing and distance codes, each one more cell where it is not known."""
        unknown = np.array([self.cells, self.d_edges.size + 1])
        out: NDArray[Any] = np.where(known[:, None], codes, unknown)
        return out

    def _forget(self, idx: NDArray[np.int64]) -> None:
        """A new episode in environments ``idx``: the goal not yet seen, the heading 0."""
        self.seen_bearing[idx] = np.nan
        self.cam_bearing[idx] = np.nan
        self.tracker.forget(idx)
        self.est.forget(idx)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float64], dict[str, Any]]:
        """As the simulator's, with the state columns."""
        obs, info = super().reset(seed=seed, options=options)
        self._forget(np.arange(self.num_envs))
        return np.hstack([obs, self._codes(obs, np.arange(self.num_envs))]), info

    def step(self, actions: object) -> tuple[NDArray[np.float64], Any, Any, Any, dict[str, Any]]:
        """As :meth:`VecSoccerEnv.step`, the state read before an ended episode's reset."""
        a = check_actions(actions, self.num_envs)
        reward, terminated, truncated, info = self._core.step(a)
        self.tracker.move(a)  # goal_cam reads its heading
        if self._uses_est:
            self.est.move(a)
        cam = self._core.observe()
        obs = np.hstack([cam, self._codes(cam, np.arange(self.num_envs))])
        ended = terminated | truncated
        info["final_obs"] = obs.copy()
        if ended.any():
            idx = np.nonzero(ended)[0]
            self._core.reset_envs(idx)
            self._forget(idx)
            cam = self._core.observe(idx)
            obs[idx] = np.hstack([cam, self._codes(cam, idx)])
        return obs, reward, terminated, truncated, info


def run(args: argparse.Namespace, features: list[str], cells: int) -> dict[str, Any]:
    """Learn online on the true state, then evaluate the greedy table."""
    cfg = replace(LearnConfig(), episodes=args.episodes)
    d_edges = np.asarray([float(x) for x in args.dist_edges.split(",")])

    def make_env(n: int, seed: int | None) -> TrueStateEnv:
        return TrueStateEnv(
            n, task=args.task, seed=seed, features=features, cells=cells, d_edges=d_edges,
            alpha=args.alpha, beta=args.beta, pose_gain=args.pose_gain,
        )  # fmt: skip

    probe = make_env(1, 0)
    encoder = DiscreteEncoder(probe.state_columns)
    _, learner, seeds = online_learner(args.task, encoder, seed=args.seed, config=cfg)
    t0 = time.perf_counter()
    learner.fit(make_env(cfg.num_envs, seeds["env"]))
    learn_s = time.perf_counter() - t0
    table = learner.table_
    policy = table_policy(table, encoder, args.task, config=cfg, seed=args.seed + 1000)
    ev = evaluate_policy(make_env(250, args.seed + 1000), policy, 1000)
    return {
        "task": args.task,
        "features": features,
        "cells": cells,
        "dist_edges": d_edges.tolist(),
        "seed": args.seed,
        "gains": [args.alpha, args.beta, args.pose_gain],
        "episodes": args.episodes,
        "states": int(table.n_states),
        "success_rate": ev.success_rate,
        "successes": ev.successes,
        "fallback": [ev.fallback_decisions, ev.decisions],
        "learn_success_last_tenth": learner.stats_.last_success_rate,
        "learn_s": round(learn_s, 1),
    }


def main() -> None:
    """Every feature set and cell count, one JSON line each."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--task", choices=["shoot"], default="shoot", help="shooting only: no partner feature"
    )
    ap.add_argument(
        "--features",
        action="append",
        help="comma-separated subset of " + ",".join([*CLONE.FEATURES, *TRACKED]),
    )
    ap.add_argument("--cells", type=int, nargs="+", default=[5])
    ap.add_argument("--dist-edges", default="0.3,0.6,1.0,1.5", help="ball distance cuts (m)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--alpha", type=float, default=0.8, help="ball trackers' position gain")
    ap.add_argument("--beta", type=float, default=0.5, help="ball trackers' velocity gain")
    ap.add_argument("--pose-gain", type=float, default=1.0, help="est: weight of a goal fix")
    ap.add_argument("--episodes", type=int, default=LearnConfig().episodes)
    args = ap.parse_args()
    for feats in args.features or ["ball,goal"]:
        for cells in args.cells:
            print(json.dumps(run(args, feats.split(","), cells)), flush=True)


if __name__ == "__main__":
    main()

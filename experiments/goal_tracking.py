"""The goal tracked out of view with its CVA model: the state ball + goal, the goal predicted.

    python experiments/goal_tracking.py --models DIR [--goal-models DIR] --seed 1 \
        [--goal-dims 1] [--track 30]

A probe of issue 14 (docs/learning-experiments.md, round 6): the oracle plans on
the robot's pose relative to the goal, which the camera sees in about a fifth
of the ticks.  The goal is static, so its identified model (Eq. 2) predicts
how its state moves with the robot's own commands:

    mu(t + 1) = A mu(t) + B (u(t) - u_mean)

The state is the ball's first 2 CVA states (as ``LearnConfig()``) and the
goal's first ``--goal-dims`` states; while the goal is out of view, its state is
that of the last frame it was seen in, carried forward with the commands sent
since (for up to ``--track`` frames, then ``lost``).  ``--goal-models`` takes the
goal model from another folder (e.g. one identified at the task gait, ``cvatool
sim --task explore --set explore.speed=none --set explore.steer_deg=none``).
Learning and evaluation as ``cvatool learn`` / ``cvatool evaluate --episodes 1000
--seed SEED+1000 --num-envs 250``; ``--clone LOG`` copies a log's most taken
action in each state instead of learning; prints one JSON line.
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cvatool.ident.model import Model, past_states
from cvatool.io import read_model
from cvatool.rl._from_logs import log_transitions, read_rewarded_logs
from cvatool.rl.config import LearnConfig
from cvatool.rl.evaluate import evaluate_table
from cvatool.rl.learn import make_encoder, online_learner
from cvatool.rl.offline import OfflineQ
from cvatool.rl.quantize import StateIndex, quantize
from cvatool.rl.states import CVAEncoder


class TrackedGoalEncoder(CVAEncoder):
    """Ball as the default CVA state; the goal's mu carried through its unseen frames."""

    def __init__(
        self, ball: Model, goal: Model, goal_dims: int, track: int, goal_bins: list[float]
    ) -> None:
        super().__init__([ball, goal], dims={"ball": 2, "goal": goal_dims})
        self.track = track
        self.goal_bins = goal_bins
        self._ball = CVAEncoder([ball], self.bins, True, True, False, {"ball": 2})
        self.history = max(ball.l, goal.l) + track
        self._goal_idx = np.array([self.obs_columns.index(c) for c in goal.outputs])

    def _goal_mu(
        self, u_hist: NDArray[np.float64], y_hist: NDArray[np.float64], n_hist: NDArray[np.int64]
    ) -> NDArray[np.float64]:
        g = self.models[1]
        k = self.dims[1]
        rows = y_hist.shape[0]
        out = np.full((rows, k), np.nan)
        todo = np.ones(rows, dtype=bool)
        for j in range(self.track + 1):  # the newest frame j back whose window is seen
            lags = [y_hist[:, j + i][:, self._goal_idx] for i in range(g.l)]
            ok = todo & (n_hist >= j + g.l)
            for lag in lags:
                ok &= np.isfinite(lag).all(axis=1)
            if not ok.any():
                continue
            todo &= ~ok
            mu = past_states(g, [None] * g.l, [lag[ok] for lag in lags])  # mu(t - j + 1)
            for i in range(j, 0, -1):  # then u(t - j) .. u(t - 1); u(t) at its mean
                u = u_hist[ok, i - 1] - g.input_mean
                mu = mu + np.nan_to_num(u) @ g.B.T
                mu = mu @ g.A.T
            out[ok] = mu[:, :k]
        return out

    def mu(
        self, u_hist: NDArray[np.float64], y_hist: NDArray[np.float64], n_hist: NDArray[np.int64]
    ) -> NDArray[np.float64]:
        """The ball's kept mu, then the tracked goal's."""
        return np.concatenate(
            [self._ball.mu(u_hist, y_hist, n_hist), self._goal_mu(u_hist, y_hist, n_hist)], axis=1
        )

    def encode(
        self, u_hist: NDArray[np.float64], y_hist: NDArray[np.float64], n_hist: NDArray[np.int64]
    ) -> NDArray[np.int32]:
        """Quantized ball (the paper's bins) and tracked goal (``goal_bins``)."""
        mu = self.mu(u_hist, y_hist, n_hist)
        return np.concatenate(
            [quantize(mu[:, :2], self.bins), quantize(mu[:, 2:], self.goal_bins)], axis=1
        )


def main() -> None:
    """Learn (or clone) in the ball + tracked-goal state, evaluate, print JSON."""
    p = argparse.ArgumentParser()
    p.add_argument("--models", required=True, help="shoot models from `cvatool identify -o`")
    p.add_argument("--goal-models", help="take goal.json from this folder instead")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--episodes", type=int, default=20_000)
    p.add_argument(
        "--plan-every", type=int, default=LearnConfig().plan_every, help="as cvatool learn's"
    )
    p.add_argument("--goal-dims", type=int, default=1)
    p.add_argument("--track", type=int, default=30)
    p.add_argument("--goal-bins", default="-2,-1,1,2", help="cell edges of the goal's states")
    p.add_argument(
        "--clone",
        metavar="LOG",
        help="instead of learning online, copy the most taken action of each state of LOG "
        "(behaviour cloning, offline with support 1; e.g. an oracle's log)",
    )
    args = p.parse_args()
    cfg = LearnConfig(episodes=args.episodes, num_envs=256, plan_every=args.plan_every)
    _, models = make_encoder("shoot", args.models, LearnConfig(agents=("ball", "goal")))
    ball = next(m for m in models if m.agent == "ball")
    goal = next(m for m in models if m.agent == "goal")
    if args.goal_models:
        goal = read_model(f"{args.goal_models}/goal.json")
    goal_bins = [float(b) for b in args.goal_bins.split(",")]
    enc = TrackedGoalEncoder(ball, goal, args.goal_dims, args.track, goal_bins)
    t0 = time.perf_counter()
    if args.clone:
        index = StateIndex(len(enc.state_columns))
        logs = read_rewarded_logs([args.clone], None)
        tr = log_transitions(logs, enc, index, cfg, cfg.min_hold_for("shoot"))
        table = OfflineQ(cfg.n_actions, tol=cfg.tol, support=1.0).fit(tr, len(index))
        table = table.to_table(index)
    else:
        env, learner, _ = online_learner("shoot", enc, seed=args.seed, config=cfg)
        learner.fit(env)
        table = learner.table_
    seconds = time.perf_counter() - t0
    ev = evaluate_table(table, enc, "shoot", config=cfg, seed=args.seed + 1000, num_envs=250)
    out: dict[str, Any] = {
        "seed": args.seed,
        "goal_models": args.goal_models or args.models,
        "goal_dims": args.goal_dims,
        "track": args.track,
        "goal_bins": args.goal_bins,
        "clone": args.clone,
        "success": round(100 * ev.success_rate, 1),
        "states": len(table.index),
        "learn_seconds": round(seconds, 1),
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()

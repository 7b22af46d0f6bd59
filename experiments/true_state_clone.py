r"""The oracle copied in a state of the true geometry, cut into cells (issue 14's shooting limit).

    python experiments/true_state_clone.py --log L-oracle.parquet --features ball,goal \\
        --cells 5 8 12 [--fallback random]

A probe of issue 14 (docs/learning-experiments.md, round 7).  Round 6 copied
the oracle's most taken action in each state of the camera features (CVA
states, the current position, the goal tracked with its model) and never
passed 19 %; it left open whether the 5-cell quantization or the camera
(the goal out of view, the tracking's error) loses what the oracle uses.
Here the state is built from the true poses of the log (``truth.*``), never
the camera, from features of the learner's frame:

* ``ball``: the ball's bearing and distance;
* ``goal``: the goal centre's bearing;
* ``align``: the angle at the ball between the learner and the goal
  (0: the ball lies on the line from the learner to the goal);
* ``speed``: the sign of the ball's speed towards the learner;
* ``vel``: the ball's velocity, its direction in the learner's frame (sectors)
  and its speed (below 0.05, 0.05-0.4, above 0.4 m/s).

Bearings and ``align`` are cut into ``--cells`` equal sectors of the circle,
the distance at the quantiles of the log.  The copy is the oracle's most taken
action in each state of its log (behaviour cloning over rows), held
``--hold`` ticks (the oracle's 4) and evaluated on 1000 episodes (seed
``--seed`` + 1000, 250 environments) from the same true state; a state the
log never reached falls back to the script (``--fallback random``: a random
action).  One JSON line per setting.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from cvatool import sim
from cvatool.rl._from_logs import log_actions
from cvatool.rl.evaluate import evaluate_policy

FEATURES = ("ball", "goal", "align", "speed", "vel")
Float = NDArray[np.float64]


def _wrap(a: Float) -> Float:
    out: Float = (a + np.pi) % (2 * np.pi) - np.pi
    return out


def geometry(
    rx: Float, ry: Float, th: Float, bx: Float, by: Float, bvx: Float, bvy: Float, goal_x: float
) -> dict[str, Float]:
    """The features (radians and metres) of poses and ball states, arrays of one shape."""
    to_ball = np.arctan2(by - ry, bx - rx)
    dist = np.hypot(bx - rx, by - ry)
    toward = -((bx - rx) * bvx + (by - ry) * bvy) / np.maximum(dist, 1e-9)
    return {
        "ball_bearing": _wrap(to_ball - th),
        "ball_distance": dist,
        "goal_bearing": _wrap(np.arctan2(-ry, goal_x - rx) - th),
        "align": _wrap(np.arctan2(-by, goal_x - bx) - to_ball),
        "toward": toward,
        "vel_bearing": _wrap(np.arctan2(bvy, bvx) - th),
        "vel_speed": np.hypot(bvx, bvy),
    }


def codes(g: dict[str, Float], features: Sequence[str], cells: int, d_edges: Float) -> NDArray[Any]:
    """The state rows (one column per quantized feature)."""
    sector = 2 * np.pi / cells
    cols: list[NDArray[Any]] = []
    if "ball" in features:
        cols += [
            np.floor((g["ball_bearing"] + np.pi) / sector),
            np.searchsorted(d_edges, g["ball_distance"]),
        ]
    if "goal" in features:
        cols.append(np.floor((g["goal_bearing"] + np.pi) / sector))
    if "align" in features:
        cols.append(np.floor((g["align"] + np.pi) / sector))
    if "speed" in features:
        cols.append((g["toward"] > 0.05).astype(float))
    if "vel" in features:  # the ball's velocity: its direction in sectors, its speed in 3
        cols += [
            np.floor((g["vel_bearing"] + np.pi) / sector),
            np.digitize(g["vel_speed"], [0.05, 0.4]),
        ]
    return np.stack(cols, axis=1).astype(np.int64)


class TrueStateClone:
    """A table of actions over true-geometry states, run on the simulator's true state."""

    def __init__(
        self,
        env: Any,
        table: dict[tuple[int, ...], int],
        features: Sequence[str],
        cells: int,
        d_edges: Float,
        hold: int,
        fallback: str = "script",
    ) -> None:
        self.env, self.table, self.features = env, table, features
        self.fallback, self.rng = fallback, np.random.default_rng(0)
        self.cells, self.d_edges, self.hold = cells, d_edges, hold
        self.goal_x = env.settings.field.length / 2
        self.width = float(env.settings.camera.width_px)
        self.decisions_ = 0
        self.fallbacks_ = 0

    def _decide(self, obs: Float, idx: NDArray[np.int64]) -> None:
        w = self.env.world
        g = geometry(
            w.rx[idx, 0],
            w.ry[idx, 0],
            w.th[idx, 0],
            w.bx[idx],
            w.by[idx],
            w.bvx[idx],
            w.bvy[idx],
            self.goal_x,
        )
        rows = codes(g, self.features, self.cells, self.d_edges)
        script = (
            sim.scripted_policy(obs[idx], image_width=self.width)
            if self.fallback == "script"
            else self.rng.integers(0, 7, idx.size)
        )
        for j, row in enumerate(map(tuple, rows.tolist())):
            a = self.table.get(row)
            self.fallbacks_ += a is None
            self.action[idx[j]] = script[j] if a is None else a
        self.decisions_ += idx.size
        self.left[idx] = self.hold

    def reset(self, obs: Float, feature_names: Sequence[str]) -> NDArray[np.int64]:
        """Decide in every environment."""
        n = obs.shape[0]
        self.action = np.zeros(n, dtype=np.int64)
        self.left = np.zeros(n, dtype=np.int64)
        self._decide(obs, np.arange(n))
        return self.action.copy()

    def step(
        self, obs: Float, ended: NDArray[np.bool_], final_obs: Float | None
    ) -> NDArray[np.int64]:
        """Hold, or decide again where the hold ran out or an episode began."""
        self.left -= 1
        need = (self.left <= 0) | np.asarray(ended, dtype=bool)
        if need.any():
            self._decide(obs, np.flatnonzero(need))
        return self.action.copy()


def main() -> None:
    """Build each copy from the log and evaluate it."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--log", action="append", required=True, help="an oracle log (repeat for more)")
    ap.add_argument(
        "--features", action="append", help="comma-separated subset of " + ",".join(FEATURES)
    )
    ap.add_argument("--cells", type=int, nargs="+", default=[5])
    ap.add_argument("--hold", type=int, default=4)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--fallback", choices=["script", "random"], default="script")
    args = ap.parse_args()
    log = pd.concat([pd.read_parquet(p) for p in args.log], ignore_index=True)
    settings = sim.Settings()
    t = {
        c: log[f"truth.{c}"].to_numpy(float)
        for c in (
            "learner.x",
            "learner.y",
            "learner.theta",
            "ball.x",
            "ball.y",
            "ball.vx",
            "ball.vy",
        )
    }
    g = geometry(
        t["learner.x"],
        t["learner.y"],
        t["learner.theta"],
        t["ball.x"],
        t["ball.y"],
        t["ball.vx"],
        t["ball.vy"],
        settings.field.length / 2,
    )
    u = log[["u.v", "u.phi"]].to_numpy(float)
    acts = log_actions(u, ["u.v", "u.phi"], args.log[0])
    for feats in args.features or ["ball,goal"]:
        features = feats.split(",")
        for cells in args.cells:
            d_edges = np.quantile(g["ball_distance"], np.linspace(0, 1, cells + 1)[1:-1])
            rows = codes(g, features, cells, d_edges)
            frame = pd.DataFrame(rows)
            frame["a"] = acts
            counts = frame.value_counts().reset_index(name="n")
            best = counts.sort_values("n", ascending=False).drop_duplicates(
                list(range(rows.shape[1]))
            )
            table = {
                tuple(int(x) for x in r[: rows.shape[1]]): int(r[rows.shape[1]])
                for r in best.to_numpy()
            }
            env = sim.VecSoccerEnv(250, task="shoot", seed=args.seed + 1000)
            pol = TrueStateClone(env, table, features, cells, d_edges, args.hold, args.fallback)
            ev = evaluate_policy(env, pol, args.episodes)
            agree = float(
                (
                    frame.groupby(list(range(rows.shape[1])))["a"].agg(
                        lambda x: x.value_counts().iloc[0] / len(x)
                    )
                    * 1
                ).mean()
            )
            print(
                json.dumps(
                    {
                        "features": features,
                        "cells": cells,
                        "states": len(table),
                        "success_rate": ev.success_rate,
                        "successes": ev.successes,
                        "fallback": [pol.fallbacks_, pol.decisions_],
                        "mean_state_agreement": round(agree, 3),
                    }
                ),
                flush=True,
            )


if __name__ == "__main__":
    main()

"""Hand-written camera-only shooting controllers: what the ball's image gives without learning.

    python experiments/camera_controllers.py [--episodes 1000] [--seed 1001]

A probe of issue 14 (docs/learning-experiments.md, round 6).  Each controller
drives at the ball as the script does (``cvatool.sim.agents.scripted_policy``:
forward, turning towards the ball's image side outside a dead band, straight
back when the ball is not seen), aiming at ``xc + k (xc - xc_prev)`` (lead
pursuit: where the ball's image column is going) and, with ``wait``, stopping
while the ball, centred, comes nearer (its image row growing by more than
``wait`` px a frame).  Prints one JSON line per (k, dead band, wait).
"""

from __future__ import annotations

import argparse
import itertools
import json
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from cvatool import sim
from cvatool.rl.evaluate import evaluate_policy
from cvatool.sim.agents import BACK, FORWARD, LEFT, RIGHT
from cvatool.sim.world import action_id

STOP = action_id(0, 0)


class LeadPursuit:
    """Drive at the ball's image column led by ``k`` frames of its motion (a batched policy)."""

    def __init__(self, k: float, dead: float, wait: float | None, width: float = 256.0) -> None:
        self.k, self.dead, self.wait, self.centre = k, dead, wait, width / 2

    def reset(self, obs: NDArray[np.float64], feature_names: Sequence[str]) -> NDArray[np.int64]:
        """First actions; the ball's columns are found by name."""
        names = list(feature_names)
        self.ix, self.iy = names.index("y.ball.xc"), names.index("y.ball.yc")
        self.prev = np.full((obs.shape[0], 2), np.nan)
        return self._act(obs)

    def step(
        self, obs: NDArray[np.float64], ended: NDArray[np.bool_], final_obs: object
    ) -> NDArray[np.int64]:
        """Next actions; a new episode forgets the last frame."""
        self.prev[ended] = np.nan
        return self._act(obs)

    def _act(self, obs: NDArray[np.float64]) -> NDArray[np.int64]:
        xc, yc = obs[:, self.ix], obs[:, self.iy]
        dx = np.nan_to_num(xc - self.prev[:, 0])
        err = xc + self.k * dx - self.centre
        a = np.where(err < -self.dead, LEFT, np.where(err > self.dead, RIGHT, FORWARD))
        if self.wait is not None:
            coming = np.nan_to_num(yc - self.prev[:, 1]) > self.wait
            a = np.where(coming & (np.abs(err) <= self.dead), STOP, a)
        self.prev = np.stack([xc, yc], axis=1)
        return np.where(np.isnan(xc), BACK, a).astype(np.int64)


def main() -> None:
    """Evaluate the grid of controllers and print their success rates."""
    p = argparse.ArgumentParser()
    p.add_argument("--episodes", type=int, default=1000)
    p.add_argument("--seed", type=int, default=1001)
    args = p.parse_args()
    for k, dead, wait in itertools.product([0, 1, 2, 4, 8], [4, 8, 16], [None, 0.5]):
        env = sim.VecSoccerEnv(250, task="shoot", seed=args.seed)
        ev = evaluate_policy(env, LeadPursuit(k, dead, wait), args.episodes)
        row = {"k": k, "dead": dead, "wait": wait, "success": round(100 * ev.success_rate, 1)}
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()

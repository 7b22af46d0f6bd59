"""The state as the CVA model's prediction of the ball's image position h frames ahead.

    python experiments/predicted_state.py --models DIR --seed 1 --h 5 [--bins -2,-1,1,2]

A probe of issue 14 (docs/learning-experiments.md, round 6): the paper's
argument for the CVA state is that it predicts the future.  Here the state is
that prediction made explicit:

    y_hat(t + 1 + h) - output_mean = C A^h mu(t + 1)

with mu(t + 1) the newest frame's CVA state (every one of the ball's states,
inputs at their means, as ``LearnConfig()``), divided by the output's standard
deviation and cut at the bins, like the current position (``--state
current``), which is ``h = 0`` up to the one-frame filter.  ``--h 0,5`` stacks
several horizons.  Learning and evaluation as ``cvatool learn`` (the same seeds,
``LearnConfig()`` with 256 environments) and ``cvatool evaluate --episodes 1000
--seed SEED+1000 --num-envs 250``; prints one JSON line.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cvatool.ident.model import Model
from cvatool.rl.config import LearnConfig
from cvatool.rl.evaluate import evaluate_table
from cvatool.rl.learn import make_encoder, online_learner
from cvatool.rl.quantize import quantize
from cvatool.rl.states import CVAEncoder


class PredictedEncoder(CVAEncoder):
    """Quantized ``C A^h mu(t + 1) / std(y)`` of one agent, for each horizon ``h``."""

    def __init__(self, model: Model, bins: Sequence[float], horizons: Sequence[int]) -> None:
        super().__init__([model], bins, True, True, False, {model.agent: model.n})
        self.horizons = [int(h) for h in horizons]
        self._maps = [(np.linalg.matrix_power(model.A, h).T @ model.C.T) for h in self.horizons]
        self._std = model.output_std

    @property
    def state_columns(self) -> list[str]:
        """``s.<agent>.h<h>.<feature>`` for each horizon and output."""
        e = self.models[0]
        return [f"s.{e.agent}.h{h}.{c.split('.')[-1]}" for h in self.horizons for c in e.outputs]

    def encode(
        self, u_hist: NDArray[np.float64], y_hist: NDArray[np.float64], n_hist: NDArray[np.int64]
    ) -> NDArray[np.int32]:
        """The predicted outputs of every horizon, standardized and quantized."""
        mu = self.mu(u_hist, y_hist, n_hist)
        return quantize(np.concatenate([mu @ m / self._std for m in self._maps], axis=1), self.bins)


def main() -> None:
    """Learn online in the predicted-position state, evaluate, print JSON."""
    p = argparse.ArgumentParser()
    p.add_argument("--models", required=True, help="shoot models from `cvatool identify -o`")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--episodes", type=int, default=20_000)
    p.add_argument(
        "--plan-every", type=int, default=LearnConfig().plan_every, help="as cvatool learn's"
    )
    p.add_argument("--h", default="5", help="comma-separated horizons (frames)")
    p.add_argument("--bins", default="-2,-1,1,2")
    args = p.parse_args()
    cfg = LearnConfig(episodes=args.episodes, num_envs=256, plan_every=args.plan_every)
    _, models = make_encoder("shoot", args.models, cfg)
    ball = next(m for m in models if m.agent == "ball")
    enc = PredictedEncoder(ball, [float(b) for b in args.bins.split(",")], args.h.split(","))
    t0 = time.perf_counter()
    env, learner, _ = online_learner("shoot", enc, seed=args.seed, config=cfg)
    learner.fit(env)
    seconds = time.perf_counter() - t0
    ev = evaluate_table(
        learner.table_, enc, "shoot", config=cfg, seed=args.seed + 1000, num_envs=250
    )
    out: dict[str, Any] = {
        "seed": args.seed,
        "h": enc.horizons,
        "bins": args.bins,
        "success": round(100 * ev.success_rate, 1),
        "states": len(learner.table_.index),
        "learn_seconds": round(seconds, 1),
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()

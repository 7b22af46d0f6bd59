"""Logs of ``--policy mixed`` with another share of random segments, for offline learning.

    python experiments/mixed_share.py --task pass --episodes 20000 --seed 11 --share 0.75 -o L.pq

``cvatool sim --policy mixed`` plays segments of the script and of held random
actions, half and half (:class:`cvatool.sim.agents.MixedPolicy`, ``p_random``
0.5).  This writes the same log with ``--share`` of the segments random, so
that the offline learner's data can be compared at one size
(docs/learning-experiments.md, round 7); then ``experiments/offline_sweep.py``
learns and evaluates on it.  The generator is not the one ``cvatool sim``
gives its own mixed policy, so compare shares among logs of this script.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cvatool import io, sim
from cvatool.sim.agents import MixedPolicy


class MixedShare:
    """A ``PolicyFactory``: the simulator's mixed policy with ``share`` of its segments random."""

    def __init__(self, share: float, settings: Any) -> None:
        self.share, self.settings = share, settings

    def make(self, seed: int) -> _Mixed:
        """A fresh policy for one batch."""
        # the generator the simulator gives its own mixed policy (sim.run: [batch seed, 1])
        return _Mixed(self.share, self.settings, np.random.default_rng([seed, 1]))


class _Mixed:
    def __init__(self, share: float, settings: Any, rng: np.random.Generator) -> None:
        self.share, self.settings, self.rng = share, settings, rng

    def reset(self, obs: NDArray[np.float64], feature_names: Sequence[str]) -> NDArray[np.int64]:
        e = self.settings.explore
        self.mixed = MixedPolicy(
            obs.shape[0],
            e.hold_min,
            e.hold_max,
            self.rng,
            p_random=self.share,
            image_width=float(self.settings.camera.width_px),
        )
        return self.mixed(obs)

    def step(
        self, obs: NDArray[np.float64], ended: NDArray[np.bool_], final_obs: Any
    ) -> NDArray[np.int64]:
        self.mixed.reset(ended)
        return self.mixed(obs)


def main() -> None:
    """Simulate and write the log."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="pass")
    ap.add_argument("--episodes", type=int, default=20000)
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--share", type=float, default=0.5)
    ap.add_argument("-o", "--output", required=True)
    args = ap.parse_args()
    settings = sim.Settings()
    log = sim.run(
        args.task,
        episodes=args.episodes,
        seed=args.seed,
        settings=settings,
        policy=MixedShare(args.share, settings),
    )
    io.write_log(log, args.output)
    print(f"{args.output}: {len(log.table)} rows, {args.episodes} episodes, share {args.share}")


if __name__ == "__main__":
    main()

"""Held-out log det of the one-step error per l (cvatool.ident.crossval), for the opponents.

For each seed and strategy, the explore log of ``cvatool reproduce tables`` is
simulated; for l = 1..5 the opponent's (and, in the stationary log, every
agent's) leave-one-episode-out score at its best n is shown on the windows
valid at l + 1, beside l + 1's, with the gain and its standard error
(the comparison ``l_rule="cv-1se"`` makes).

Usage::

    python experiments/cv_profile.py 0,1 [robot.lag=0.2 ...]
"""

from __future__ import annotations

import argparse

from cvatool import sim
from cvatool.errors import IdentificationError
from cvatool.ident import crossval as cv
from cvatool.ident.agents import log_chunks
from cvatool.ident.episodes import accumulate_episodes
from cvatool.ident.options import SearchOptions


def main() -> None:
    """Command-line entry point (see the module's docstring)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("seeds", help="comma-separated seeds, e.g. 0,1")
    p.add_argument("overrides", nargs="*", metavar="KEY=VALUE", help="simulator settings")
    args = p.parse_args()
    seeds = [int(x) for x in args.seeds.split(",")]
    settings = sim.Settings().with_overrides(args.overrides)
    opts = SearchOptions()
    for seed in seeds:
        for strat in ("stationary", "random", "forward-left", "forward-right"):
            log = sim.run("explore", strat, episodes=5, steps=2000, seed=seed, settings=settings)
            ep = accumulate_episodes(log_chunks(log))
            for a in ep.agents:
                if strat != "stationary" and a != "agent":
                    continue
                out = []
                for lag in range(1, 6):
                    try:
                        h = cv.heldout_scores(ep.agents[a], opts, lag, lag + 1)
                        t = cv.heldout_scores(ep.agents[a], opts, lag + 1, lag + 1)
                    except IdentificationError as e:
                        out.append(f"{lag}: {e.problem[:50]}")
                        break
                    g, se = cv._difference(h, t)
                    out.append(
                        f"{lag}->{lag + 1}: {h.pooled[h.best()]:.2f}(n{h.ns[h.best()]})"
                        f"->{t.pooled[t.best()]:.2f}(n{t.ns[t.best()]}) "
                        f"gain {g:.2f}+-{se:.2f}"
                    )
                print(seed, strat, a, " | ".join(out))


if __name__ == "__main__":
    main()

"""Check whether models from the slow ``explore`` gait describe the learner in the tasks.

For a world (``--set`` overrides, e.g. the defaults), identify ball, goal, line and
the stationary opponent on a 10 000-step ``explore`` log at the identification gait
(``explore.speed``/``explore.steer_deg`` as set), and on one at the task gait
(``explore.speed=none``: the robot's own speed and steering); then predict one step
ahead, with each model, an independent task-gait ``explore`` log and a ``shoot``
log driven by the scripted policy.  Prints the RMS one-step error (px) per agent.

Usage::

    python experiments/gait_tradeoff.py [--set KEY=VALUE ...]
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from cvatool import sim
from cvatool.contract import Log
from cvatool.errors import IdentificationError
from cvatool.ident.agents import identify_log
from cvatool.ident.model import Model
from cvatool.ident.predict import prediction_table, summarize_errors


def models(log: Log) -> dict[str, Model]:
    """The identified model of every agent of ``log`` that could be identified."""
    out = {}
    for agent, ident in identify_log(log).items():
        if not isinstance(ident, IdentificationError):
            out[agent] = Model.of(ident, "explore")
    return out


def rms(model: Model, log: Log) -> tuple[float, int]:
    """RMS one-step error over the features (px) and the fewest predicted steps."""
    errs = summarize_errors(model, prediction_table(model, log))
    n = min(e.predicted for e in errs)
    return float(np.sqrt(np.mean([e.rms**2 for e in errs]))), n


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point (see the module's docstring)."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--set", dest="overrides", action="append", default=[])
    args = ap.parse_args(argv)
    world = sim.Settings().with_overrides(args.overrides)
    task_gait = world.with_overrides(["explore.speed=none", "explore.steer_deg=none"])
    slow = models(sim.run("explore", "stationary", episodes=5, steps=2000, seed=0, settings=world))
    fast = models(
        sim.run("explore", "stationary", episodes=5, steps=2000, seed=2, settings=task_gait)
    )
    targets = {
        "explore at task gait": sim.run(
            "explore", "stationary", episodes=5, steps=2000, seed=1, settings=task_gait
        ),
        "explore at id gait": sim.run(
            "explore", "stationary", episodes=5, steps=2000, seed=1, settings=world
        ),
        "shoot, scripted": sim.run(
            "shoot", "none", episodes=400, seed=1, settings=world, policy="scripted"
        ),
    }
    print(f"# --set {' '.join(args.overrides) or '(defaults)'}")
    print(
        "| log predicted | agent | model from id gait: (l, n) RMS px | "
        "model from task gait: (l, n) RMS px | ratio |"
    )
    print("|---|---|---|---|---|")
    for name, log in targets.items():
        for agent in ("ball", "goal", "line", "agent"):
            if agent not in log.agents or agent not in slow or agent not in fast:
                continue
            a, na = rms(slow[agent], log)
            b, nb = rms(fast[agent], log)
            print(
                f"| {name} | {agent} | ({slow[agent].l}, {slow[agent].n}) {a:.2f} (N={na}) | "
                f"({fast[agent].l}, {fast[agent].n}) {b:.2f} (N={nb}) | {a / b:.2f} |"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())

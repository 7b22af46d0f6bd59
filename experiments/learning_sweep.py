"""Issue 14's learning experiments: identify (or reuse) models, learn, evaluate; one JSON row each.

    python experiments/learning_sweep.py --models-seed 0 --seeds 0 1 --episodes 20000 \
        --config agents=ball dims=ball:2 [--gait task] [--label NAME]

``--config`` takes LearnConfig fields as ``key=value`` (tuples comma-separated,
``dims`` as ``agent:k,agent:k``).  Models are identified once per (task, gait,
models seed) into ``out/learning_models/`` from the default pipeline's explore
log (4 x 10 000 steps, ``reproduce.learning.identify_models``); ``--gait task``
explores at the task gait (``explore.speed=none explore.steer_deg=none``).
Evaluation: 1000 episodes, seed = learning seed + 1000, the task's defaults.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import fields, replace
from pathlib import Path

from cvatool.reproduce.learning import identify_models
from cvatool.rl.config import LearnConfig
from cvatool.rl.evaluate import evaluate_named_policy
from cvatool.rl.learn import learn_online, make_encoder
from cvatool.rl.qtable import write_qtable

ROOT = Path(__file__).resolve().parents[1] / "out" / "learning_models"


def parse_config(items: list[str], paper: bool) -> LearnConfig:
    """``LearnConfig()`` (or ``paper()``) with ``FIELD=VALUE`` items parsed by the field's type."""
    base = LearnConfig.paper() if paper else LearnConfig()
    kinds = {f.name: f for f in fields(LearnConfig)}
    changes: dict[str, object] = {}
    for item in items:
        key, _, raw = item.partition("=")
        if key not in kinds:
            raise SystemExit(f"unknown LearnConfig field {key!r}")
        cur = getattr(base, key)
        if key == "dims":
            changes[key] = tuple((a, int(k)) for a, k in (p.split(":") for p in raw.split(",")))
        elif key == "agents":
            changes[key] = tuple(raw.split(","))
        elif key == "bins":
            changes[key] = tuple(float(x) for x in raw.split(","))
        elif isinstance(cur, bool):
            changes[key] = raw.lower() in ("1", "true", "yes")
        elif raw.lower() == "none":
            changes[key] = None
        elif isinstance(cur, int):
            changes[key] = int(raw)
        elif isinstance(cur, float) or cur is None:
            changes[key] = float(raw)
        else:
            changes[key] = raw
    return replace(base, **changes)


def models_for(task: str, gait: str, seed: int) -> Path:
    """The task's models of ``seed`` at the gait, identified once into ``out/learning_models``."""
    folder = ROOT / f"{task}-{gait}-{seed}"
    if not (folder / "ball.json").exists():
        overrides = [] if gait == "id" else ["explore.speed=none", "explore.steer_deg=none"]
        identify_models(task, folder, seed=seed, settings_overrides=overrides)
    return folder


def main() -> None:
    """Learn and evaluate one configuration per seed; one JSON line each."""
    p = argparse.ArgumentParser()
    p.add_argument("--task", default="shoot")
    p.add_argument("--gait", choices=("id", "task"), default="id")
    p.add_argument("--models-seed", type=int, default=0)
    p.add_argument("--seeds", type=int, nargs="+", default=[0])
    p.add_argument("--episodes", type=int, default=None)
    p.add_argument("--paper", action="store_true")
    p.add_argument("--config", nargs="*", default=[])
    p.add_argument("--label", default="")
    p.add_argument("--eval-episodes", type=int, default=1000)
    args = p.parse_args()
    cfg = parse_config(args.config, args.paper)
    if args.episodes:
        cfg = replace(cfg, episodes=args.episodes)
    folder = models_for(args.task, args.gait, args.models_seed)
    for seed in args.seeds:
        t0 = time.perf_counter()
        enc, ests = make_encoder(args.task, folder, cfg)
        res = learn_online(args.task, enc, ests, seed=seed, config=cfg)
        q = Path("/tmp") / f"lsweep-{args.task}-{seed}-{time.time_ns()}.parquet"
        write_qtable(q, res.table, res.encoder, res.info)
        t1 = time.perf_counter()
        ev, _ = evaluate_named_policy(
            str(q), task=args.task, episodes=args.eval_episodes, seed=seed + 1000
        )
        q.unlink()
        print(
            json.dumps(
                {
                    "label": args.label,
                    "task": args.task,
                    "gait": args.gait,
                    "models_seed": args.models_seed,
                    "seed": seed,
                    "config": args.config,
                    "paper": args.paper,
                    "episodes": cfg.episodes,
                    "states": res.table.n_states,
                    "success": round(100 * ev.success_rate, 1),
                    "ci": [round(100 * ev.ci_low, 1), round(100 * ev.ci_high, 1)],
                    "decisions_per_ep": round(ev.decisions / max(ev.episodes, 1), 1),
                    "fallbacks": ev.fallback_decisions,
                    "steps": round(ev.mean_steps, 1),
                    "learn_s": round(t1 - t0, 1),
                    "eval_s": round(time.perf_counter() - t1, 1),
                }
            ),
            flush=True,
        )


if __name__ == "__main__":
    main()

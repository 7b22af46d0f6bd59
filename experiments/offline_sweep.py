r"""Offline learning's support rules on one log, read once: relative, count-based, pessimistic.

    python experiments/offline_sweep.py --log L.parquet --task pass --models M-1 --seed 1 \\
        --variant support=0.1 --variant support=0,min_count=50 --variant pessimism=0.05

The log is read, encoded and cut into holds once (``cvatool.rl.offline_logs.offline_data``,
as ``cvatool learn --offline`` does), then every ``--variant`` (``OfflineQ``
keywords: ``support``, ``min_count``, ``pessimism``, ``prior_visits``) is
swept to its fixed point and its greedy policy evaluated as ``cvatool
evaluate --episodes 1000 --seed SEED+1000 --num-envs 250`` runs a file
(``--eval-offset`` moves the 1000)
(``cvatool.rl.evaluate.evaluate_table``).  One JSON line per variant.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace

from cvatool.rl.config import LearnConfig
from cvatool.rl.evaluate import evaluate_table
from cvatool.rl.offline import OfflineQ
from cvatool.rl.offline_logs import offline_data

KINDS = {"support": float, "min_count": int, "pessimism": float, "prior_visits": float}


def parse_variant(text: str) -> dict[str, float | int]:
    """``key=value,key=value`` as OfflineQ keywords."""
    out: dict[str, float | int] = {}
    for item in filter(None, text.split(",")):
        key, _, value = item.partition("=")
        if key not in KINDS:
            raise SystemExit(f"unknown variant key {key!r} (known: {', '.join(KINDS)})")
        out[key] = KINDS[key](value)
    return out


def main() -> None:
    """Read the log once, then sweep and evaluate every variant."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--log", required=True, action="append")
    ap.add_argument("--task", default="pass")
    ap.add_argument("--models", required=True)
    ap.add_argument("--state", default="cva")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--eval-offset", type=int, default=1000, help="evaluate at seed + this")
    ap.add_argument("--variant", action="append", default=[])
    args = ap.parse_args()
    cfg = replace(LearnConfig(), state=args.state)
    t0 = time.perf_counter()
    d = offline_data(args.log, args.models, task=args.task, config=cfg)
    read_s = time.perf_counter() - t0
    for text in args.variant or [""]:
        kw = {"support": d.support, "prior_visits": cfg.prior_visits, **parse_variant(text)}
        t1 = time.perf_counter()
        off = OfflineQ(cfg.n_actions, tol=cfg.tol, **kw).fit(d.transitions, len(d.index))  # type: ignore[arg-type]
        ev = evaluate_table(
            off.to_table(d.index),
            d.encoder,
            args.task,
            config=cfg,
            episodes=args.episodes,
            seed=args.seed + args.eval_offset,
            num_envs=250,
        )
        row = {
            "task": args.task,
            "state": args.state,
            "seed": args.seed,
            "eval_seed": args.seed + args.eval_offset,
            "variant": kw,
            "successes": ev.successes,
            "episodes": ev.episodes,
            "success_rate": ev.success_rate,
            "fallback": [ev.fallback_decisions, ev.decisions],
            "eligible": off.coverage_.eligible_state_actions,
            "state_actions": off.coverage_.state_actions,
            "read_s": round(read_s, 1),
            "fit_eval_s": round(time.perf_counter() - t1, 1),
        }
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()

"""Dyna-style planning with the identified CVA model (issue 14's lever), against the plain refit.

    python experiments/dyna_cva.py --models DIR --seed 1 --episodes 20000 --samples 5

One online run of the shooting task with ``LearnConfig()`` (the default state:
the ball's first 2 CVA states, the paper's cells; the same seeds as
``cvatool learn --seed``, so the ``refit`` row is that command's table); then,
from the same experience:

* ``refit``: the offline fixed point of the real holds (what ``LearnConfig.refit`` does);
* ``dyna``: the same, plus ``--samples`` simulated holds per state and action
  from the identified model of the ball: mu(t) drawn from the unit Gaussian
  within the state's cells (mu has unit covariance, the other states free),
  held ``k`` ticks (the state's mean real hold) under
  ``mu' = A^k mu + sum_{j<k} A^j B (u_a - u_mean)``, quantized; reward 0 (the
  model knows nothing of goals), so they carry the model's prediction of
  where an action leads (the paper's argument: the CVA model predicts the
  next state);
* ``dyna-unseen``: model holds only for the actions never tried in a state.

Each greedy policy is evaluated on 1000 episodes (seed + 1000, 250 environments).
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from cvatool.rl.config import LearnConfig
from cvatool.rl.evaluate import evaluate_named_policy
from cvatool.rl.learn import _common_info, make_encoder, online_learner
from cvatool.rl.macro import MacroTransitions
from cvatool.rl.offline import OfflineQ
from cvatool.rl.online import SIM_ACTIONS
from cvatool.rl.qtable import write_qtable
from cvatool.rl.quantize import LOST, quantize


def model_holds(model, rows, bins, ticks, samples, gamma, rng, dims):
    """Simulated holds (state row index, action, next code, k) from the CVA model."""
    out_s, out_a, out_code, out_k = [], [], [], []
    edges = np.r_[-np.inf, np.asarray(bins), np.inf]
    n = model.n
    for i, row in enumerate(rows):
        if (row == LOST).any():
            continue
        k = max(int(round(ticks[i])), 1)
        ak = np.linalg.matrix_power(model.A, k)
        sk = sum(np.linalg.matrix_power(model.A, j) for j in range(k))
        for a in range(len(SIM_ACTIONS)):
            mu = rng.standard_normal((samples * 50, n))
            ok = np.ones(len(mu), dtype=bool)
            for d in range(dims):
                ok &= (mu[:, d] >= edges[row[d]]) & (mu[:, d] < edges[row[d] + 1])
            mu = mu[ok][:samples]
            if not len(mu):
                continue
            u = SIM_ACTIONS[a] - model.input_mean
            nxt = mu @ ak.T + (sk @ model.B @ u)[None]
            out_s += [i] * len(mu)
            out_a += [a] * len(mu)
            out_code.append(quantize(nxt[:, :dims], bins))
            out_k += [k] * len(mu)
    return (np.array(out_s), np.array(out_a), np.concatenate(out_code), np.array(out_k))


def main() -> None:
    """Run the three variants from one online run and print their success as JSON."""
    p = argparse.ArgumentParser()
    p.add_argument("--models", required=True, help="shoot models from `cvatool identify -o`")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--episodes", type=int, default=20_000)
    p.add_argument("--samples", type=int, default=5)
    p.add_argument("--num-envs", type=int, default=256)
    args = p.parse_args()
    cfg = LearnConfig(episodes=args.episodes, num_envs=args.num_envs)
    enc, ests = make_encoder("shoot", args.models, cfg)
    ball = next(e for e in ests if e.agent == "ball")
    dims = min(cfg.dims_map.get("ball", ball.n), ball.n)
    # the environments and learner of `cvatool learn` (the refit's transitions are kept)
    env, ol, _ = online_learner("shoot", enc, seed=args.seed, config=replace(cfg, refit=True))
    ol.fit(env)
    table, real = ol.table_, ol.transitions_
    index = table.index
    rows = index.rows()
    n_states = len(index)
    hold = np.bincount(real.state, weights=real.ticks, minlength=n_states) / np.maximum(
        np.bincount(real.state, minlength=n_states), 1
    )
    rng = np.random.default_rng(args.seed)
    s, a, code, k = model_holds(ball, rows, cfg.bins, hold, args.samples, cfg.gamma, rng, dims)
    nxt = index.lookup(code, add=False)
    keep = nxt >= 0
    seen = table.visits[:n_states] > 0
    results = {}
    for name in ("refit", "dyna", "dyna-unseen"):
        tr = real
        if name != "refit":
            sel = keep & (~seen[s, a] if name == "dyna-unseen" else True)
            m = int(sel.sum())
            tr = MacroTransitions(
                np.r_[real.state, s[sel]],
                np.r_[real.action, a[sel]],
                np.r_[real.reward, np.zeros(m)],
                np.r_[real.discount, cfg.gamma ** k[sel]],
                np.r_[real.next_state, nxt[sel]],
                np.r_[real.terminated, np.zeros(m, bool)],
                np.r_[real.ticks, k[sel]],
            )
        off = OfflineQ(7, tol=cfg.refit_tol).fit(tr, n_states)
        q = off.to_table(index)
        path = Path(f"/tmp/dyna-{name}-{args.seed}.parquet")
        write_qtable(
            path,
            q,
            enc,
            _common_info(
                enc, ests, cfg, mode="online", task="shoot", min_hold=cfg.min_hold_for("shoot")
            ),
        )
        ev, _ = evaluate_named_policy(
            str(path), task="shoot", episodes=1000, seed=args.seed + 1000, num_envs=250
        )
        results[name] = {
            "success": round(100 * ev.success_rate, 1),
            "ci": [round(100 * ev.ci_low, 1), round(100 * ev.ci_high, 1)],
            "model_holds": 0 if name == "refit" else int(sel.sum()),
        }
    print(
        json.dumps(
            {
                "seed": args.seed,
                "models": args.models,
                "episodes": args.episodes,
                "samples": args.samples,
                "states": n_states,
                "untried": int((~seen).sum()),
                **results,
            }
        )
    )


if __name__ == "__main__":
    main()

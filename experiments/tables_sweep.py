"""Issue 16's Tables 1-3 checks over seeds, settings and search rules (an experiment, not a test).

For every seed, one ``explore`` log per opponent strategy (stationary, random,
forward-left, forward-right; 10 000 steps in 5 episodes, as ``cvatool
reproduce tables``) is simulated with the given ``--set`` overrides; each
log's window statistics are accumulated once and every requested search rule
is run on them.  Each agent is classified with the default prototypes
(``cvatool.classify``).  The checks are issue 16's, as the issue states them:

C1  goal and line (in all four logs) and the stationary opponent at l = 1, class stationary;
C2  ball (in all four logs) at l = 2, class passive;
C3  random, forward-left and forward-right opponents at l >= 3 with n/p above the
    stationary opponent's, class active;
C4  the random walk's predictability at least 6 dB below both circlers'.

Search rules: ``smallest-sufficient``, ``min-aic``, ``n-stable`` (the
library's ``l_rule`` values), ``aic`` (argmin over the grid), and prototypes
defined here (``PROTOTYPES``) that run the library's engine with another step
2(b); they are candidates for phase 2, not library code.

Usage::

    python experiments/tables_sweep.py --seeds 0 1 2 3 --set dt=0.05 \
        --rules smallest-sufficient n-stable
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

from cvatool import sim
from cvatool.classify import DEFAULT_PROTOTYPES, classify_model
from cvatool.errors import IdentificationError
from cvatool.ident import crossval
from cvatool.ident import options as order
from cvatool.ident import procedure as _search
from cvatool.ident.agents import log_chunks, search_agents
from cvatool.ident.episodes import accumulate_episodes
from cvatool.ident.model import Model
from cvatool.reproduce.expectations import check_expectations

STRATEGIES = ("stationary", "random", "forward-left", "forward-right")
SHORT = {"stationary": "st", "random": "rw", "forward-left": "fl", "forward-right": "fr"}
GAP_DB = 6.0

Rule = Callable[[Any, list[int]], tuple[int, int, list[str]]]


def _first_drop(e: Any, lags: list[int]) -> tuple[int, int, list[str]]:
    """Prototype: step 2(a), then go on while the best log|R| at l+1 is clearly lower.

    ``drop`` (nats of log|R|, per feature) is the least gain that pays for one more
    frame; compared on the windows valid at l + 1 (NOTES 11).
    """
    opts = e.opts
    last = lags[-1]
    for pos, l in enumerate(lags):
        lw = min(l + 1, last)
        t = e.table(l, lw)
        hits = [r.n for r in t if r.log_det_R < opts.threshold]
        if hits:
            return l, hits[0], [f"log|R| < {opts.threshold:g} at l={l}"]
        if l == last:
            return l, _search._best(t), [f"reached l_max={last}"]
        nxt = e.table(lags[pos + 1], lw)
        gain = (min(r.log_det_R for r in t) - min(r.log_det_R for r in nxt)) / (
            e.q if PER_FEATURE else 1
        )
        if gain < DROP:
            return l, _search._best(t), [f"best log|R| fell by {gain:.3f}/feature < {DROP}"]
    raise AssertionError


DROP = 0.05
PROFILE = False

PER_FEATURE = True


def _log_drop(e: Any, lags: list[int]) -> tuple[int, int, list[str]]:
    """Prototype: as ``first-drop``, with the gain in log|R| itself (not per feature)."""
    global PER_FEATURE
    PER_FEATURE = False
    try:
        return _first_drop(e, lags)
    finally:
        PER_FEATURE = True


EPISODES: Any = None


def _cv(e: Any, lags: list[int]) -> tuple[int, int, list[str]]:
    """``cv-1se`` (cvatool.ident.crossval) on the episodes of the log being searched."""
    return crossval.cv_select(
        EPISODES.agents[e.agent],
        e.agent,
        e.opts,
        lags,
        lambda lag: _search._best(e.table(lag, lag)),
    )


def _cv_2a(e: Any, lags: list[int]) -> tuple[int, int, list[str]]:
    """Step 2(a) (threshold, docs/notes.md, note 4) first, then ``cv-1se``."""
    opts = e.opts
    last = lags[-1]
    for l in lags:
        t = e.table(l, min(l + 1, last))
        hits = [r.n for r in t if r.log_det_R < opts.threshold]
        if hits:
            return l, hits[0], [f"log|R| < {opts.threshold:g} at l={l}"]
    return _cv(e, lags)


PROTOTYPES: dict[str, Rule] = {
    "first-drop": _first_drop,
    "log-drop": _log_drop,
    "cv-1se": _cv,
    "cv-1se+2a": _cv_2a,
}


def run_rule(stats: Any, rule: str) -> Any:
    """Search every agent of ``stats`` with one rule; {agent: Identification | error}."""
    if rule in ("smallest-sufficient", "min-aic", "n-stable"):
        return search_agents(stats, order.SearchOptions(l_rule=rule))  # type: ignore[arg-type]
    if rule == "aic":
        return search_agents(stats, order.SearchOptions(procedure="aic"))
    global DROP
    name, _, arg = rule.partition(":")
    if arg:
        DROP = float(arg)
    saved = _search._paper
    _search._paper = PROTOTYPES[name]  # type: ignore[assignment]
    try:
        return search_agents(stats, order.SearchOptions())
    finally:
        _search._paper = saved


def l_profiles(stats: Any) -> dict[str, dict[int, tuple[float, int]]]:
    """Per agent and l: (smallest log|R| over n, AIC-best n), on the windows valid at l + 1."""
    out: dict[str, dict[int, float]] = {}
    opts = order.SearchOptions()
    for a, st in stats.stats.items():
        e = _search._Engine(st, opts, a, stats.inputs, stats.outputs[a])
        try:
            lags = _search._check_data(e, opts.lags())
            out[a] = {}
            for l in lags:
                lw = min(l + 1, lags[-1])
                t = e.table(l, lw)
                drop = (
                    min(r.log_det_R for r in t) - min(r.log_det_R for r in e.table(l + 1, lw))
                    if l < lags[-1]
                    else float("nan")
                )
                out[a][l] = (min(r.log_det_R for r in t), _search._best(t), drop)
        except IdentificationError:
            out[a] = {}
    return out


def one_seed(
    seed: int, overrides: Sequence[str], rules: Sequence[str], steps: int, episodes: int
) -> dict[str, list[dict[str, Any]]]:
    """Classification rows of the seed's four logs, per rule."""
    global EPISODES
    settings = sim.Settings().with_overrides(list(overrides))
    out: dict[str, list[dict[str, Any]]] = {r: [] for r in rules}
    for strategy in STRATEGIES:
        log = sim.run(
            "explore",
            strategy,
            episodes=episodes,
            steps=steps // episodes,
            seed=seed,
            settings=settings,
        )
        EPISODES = accumulate_episodes(log_chunks(log))
        stats = EPISODES.total()
        profiles = l_profiles(stats) if PROFILE else {}
        for rule in rules:
            for agent, ident in run_rule(stats, rule).items():
                if isinstance(ident, IdentificationError):
                    out[rule].append({"strategy": strategy, "agent": agent, "error": ident.problem})
                    continue
                model = Model.of(ident, source=strategy)
                row = classify_model(model, DEFAULT_PROTOTYPES)
                row["strategy"] = strategy
                row["profile"] = profiles.get(agent, {})
                row["n_windows"] = ident.n_samples
                out[rule].append(row)
    return out


def _get(rows: list[dict[str, Any]], strategy: str, agent: str) -> dict[str, Any] | None:
    for r in rows:
        if r["strategy"] == strategy and r["agent"] == agent and "error" not in r:
            return r
    return None


def checks(rows: list[dict[str, Any]]) -> dict[str, tuple[bool, str]]:
    """Issue 16's four checks (cvatool.reproduce.expectations) on one seed's rows."""
    ok_rows = [r for r in rows if "error" not in r]
    return {
        f"C{i + 1}": (e.met, "" if e.met else e.detail)
        for i, e in enumerate(check_expectations(ok_rows))
    }


def gap_db(rows: list[dict[str, Any]]) -> float:
    """C4's margin: the circlers' smaller predictability minus the random walk's (dB)."""
    rw = _get(rows, "random", "agent")
    fl = [_get(rows, s, "agent") for s in ("forward-left", "forward-right")]
    if rw is None or any(r is None for r in fl):
        return float("nan")
    return min(float(r["predictability"]) for r in fl if r is not None) - rw["predictability"]


def fmt(r: dict[str, Any] | None) -> str:
    """A table cell: ``l,n`` and the class's initial."""
    if r is None:
        return "–"
    return f"{r['l']},{r['n']}{r['class'][0]}"


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point (see the module's docstring)."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3])
    ap.add_argument("--set", dest="overrides", action="append", default=[])
    ap.add_argument("--rules", nargs="+", default=["smallest-sufficient"])
    ap.add_argument("--steps", type=int, default=10_000)
    ap.add_argument("--episodes", type=int, default=5)
    ap.add_argument("--json", help="write every row here")
    ap.add_argument("--profile", action="store_true", help="print log|R| per l of the opponents")
    ap.add_argument("--drop", type=float, default=0.05, help="first-drop's least gain")
    args = ap.parse_args(argv)
    global DROP, PROFILE
    DROP, PROFILE = args.drop, args.profile
    t0 = time.time()
    per_seed = {
        s: one_seed(s, args.overrides, args.rules, args.steps, args.episodes) for s in args.seeds
    }
    print(
        f"# --set {' '.join(args.overrides) or '(defaults)'}; seeds {args.seeds}; "
        f"{time.time() - t0:.0f} s"
    )
    for rule in args.rules:
        print(f"\n## rule {rule}")
        print(
            "| seed | goal st rw fl fr | line st rw fl fr | ball st rw fl fr | opp st | rw | fl "
            "| fr | gap dB | met |"
        )
        print("|---|---|---|---|---|---|---|---|---|---|")
        counts = {c: 0 for c in ("C1", "C2", "C3", "C4")}
        for seed, by_rule in per_seed.items():
            rows = by_rule[rule]
            ck = checks(rows)
            for c, (ok, _) in ck.items():
                counts[c] += ok
            cells = [
                " ".join(fmt(_get(rows, s, a)) for s in STRATEGIES)
                for a in ("goal", "line", "ball")
            ]
            opp = [fmt(_get(rows, s, "agent")) for s in STRATEGIES]
            met = ", ".join(c for c, (ok, _) in ck.items() if ok) or "none"
            miss = "; ".join(f"{c}: {why}" for c, (ok, why) in ck.items() if not ok and why)
            print(
                f"| {seed} | {' | '.join(cells)} | {' | '.join(opp)} | {gap_db(rows):.1f} | "
                f"{met} ({miss}) |"
            )
            if args.profile:
                for s in STRATEGIES:
                    for a in ("agent", "ball", "line", "goal"):
                        r = _get(rows, s, a)
                        if r is not None and (a == "agent" or s == "stationary"):
                            prof = " ".join(
                                f"{k}:{v:.2f}/{nb}/-{dr:.2f}"
                                for k, (v, nb, dr) in sorted(r["profile"].items())
                            )
                            print(f"    {a}/{SHORT[s]} pred {r['predictability']:.1f} dB  {prof}")
        print("counts: " + ", ".join(f"{c} {v}/{len(per_seed)}" for c, v in counts.items()))
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"set": args.overrides, "seeds": per_seed}, f, default=float)
    return 0


if __name__ == "__main__":
    sys.exit(main())

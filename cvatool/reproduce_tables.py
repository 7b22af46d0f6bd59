"""Reproduce the paper's Tables 1-3 and Figure 1 on simulated logs (``make reproduce-tables``).

For each opponent strategy of the paper (stationary, random walk, forward
left, forward right) an ``explore`` log is simulated (by default 10 000 steps,
like ``sample_data/``), and the ball, goal, line and opponent (``agent``) are
identified with the default options of ``cvatool identify``.  The result
holds, beside the paper's published numbers (:data:`PAPER_TABLE1`,
:data:`PAPER_TABLE2`, :data:`PAPER_TABLE3`, copied from the paper's text):

* Table 1: the search rows (l, n, log|R|, AIC) of the line and goal at the
  paper's l = 1 and at the l selected for them, from the ``stationary`` log;
* Table 2: every search row of the ball from the ``stationary`` log;
* Table 3: the selected (l, n) of the opponent for each strategy, with its
  predictability, so that the paper's remark (random walk far less
  predictable than forward left/right, at the same dimension) can be checked;
* the classification rows of every agent of every log, and the checks of
  issue 5's expectations, each met or not with the numbers that decide it.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .classify import DEFAULT_PROTOTYPES, MOVER_THRESHOLD_DB, classify_model

__all__ = [
    "FAR_LESS_PREDICTABLE_DB",
    "PAPER_TABLE1",
    "PAPER_TABLE2",
    "PAPER_TABLE3",
    "STRATEGIES",
    "Expectation",
    "Reproduction",
    "check_expectations",
    "reproduce_tables",
]

STRATEGIES: tuple[str, ...] = ("stationary", "random", "forward-left", "forward-right")
"""The opponent strategies of the paper's Table 3, as ``--opponent`` names."""

STRATEGY_LABELS: dict[str, str] = {
    "stationary": "stationary",
    "random": "random walk",
    "forward-left": "forward left",
    "forward-right": "forward right",
}
"""The paper's names of the strategies."""

FAR_LESS_PREDICTABLE_DB = 10.0
""""Far less predictable": at least this many dB (a factor 10 in error variance) below."""

# --- the paper's published tables (copied from the paper's text, not computed) ----------------

PAPER_TABLE1: tuple[dict[str, Any], ...] = tuple(
    {"agent": a, "l": 1, "n": n, "log_det_R": r, "aic": aic, "selected": s}
    for a, n, r, aic, s in (
        ("line", 1, 3.78, 1632, False), ("line", 2, 0.12, 126, False),
        ("line", 3, -2.14, -800, True), ("line", 4, -2.93, -1104, False),
        ("goal", 1, 3.37, 1859, False), ("goal", 2, -0.001, 121, True),
        ("goal", 3, -2.30, -1052, False), ("goal", 4, -3.79, -1802, False),
        ("goal", 5, -4.17, -1978, False), ("goal", 6, -4.41, -2070, False),
    )
)
"""The paper's Table 1, "The dimension of stationary agent" (``selected`` = the paper's ``*``)."""

PAPER_TABLE2: tuple[dict[str, Any], ...] = tuple(
    {"agent": "ball", "l": lag, "n": n, "log_det_R": r, "aic": aic, "selected": s}
    for lag, n, r, aic, s in (
        (1, 1, 5.82, 1964, False), (1, 2, 1.91, 675, False),
        (2, 1, 5.13, 1725, False), (2, 2, 0.518, 209, False),
        (2, 3, 0.342, 163, False), (2, 4, 0.232, 138, True),
        (3, 1, 5.12, 1709, False), (3, 2, 0.414, 174, False), (3, 3, 0.187, 112, False),
        (3, 4, 5.08e-3, 64, False), (3, 5, 3.98e-3, 75, False), (3, 6, 2.00e-3, 87, False),
    )
)
"""The paper's Table 2, "The dimension of passive agent (ball)"."""

PAPER_TABLE3: tuple[dict[str, Any], ...] = (
    {"strategy": "stationary", "l": 1, "n": 3}, {"strategy": "random", "l": 3, "n": 6},
    {"strategy": "forward-left", "l": 3, "n": 6}, {"strategy": "forward-right", "l": 3, "n": 6},
)
"""The paper's Table 3, "The dimension of agent (other agent)"."""


@dataclass(frozen=True)
class Expectation:
    """One expectation of issue 5, checked on our numbers."""

    name: str
    met: bool
    detail: str


@dataclass(frozen=True)
class Reproduction:
    """Our Tables 1-3 with the paper's, the classification rows and the checks.

    Attributes
    ----------
    table1, table2 : list of dict
        Search rows ``agent, l, n, log_det_R, aic, selected, n_windows`` (ours):
        Table 1 at l = 1 and at our selected l, Table 2 at every l searched.
    table3 : list of dict
        ``strategy, l, n, n_over_p, predictability, log_det_R, class, mover,
        rms_m1x`` (one-step RMS error of marker 1's x, the paper's Figure 6).
    classification : list of dict
        Classification rows of every agent of every log, with ``strategy``.
    expectations : list of Expectation
        Issue 5's expectations, met or not.
    failures : list of str
        Agents that could not be identified, with the reason.
    settings : dict
        Steps, seed and the identification options used.
    plot : object or None
        :class:`cvatool.classify.plot.PlotData` when a plot was drawn.
    """

    table1: list[dict[str, Any]]
    table2: list[dict[str, Any]]
    table3: list[dict[str, Any]]
    classification: list[dict[str, Any]]
    expectations: list[Expectation]
    failures: list[str] = field(default_factory=list)
    settings: dict[str, Any] = field(default_factory=dict)
    plot: Any = None
    paper_table1: tuple[dict[str, Any], ...] = PAPER_TABLE1
    paper_table2: tuple[dict[str, Any], ...] = PAPER_TABLE2
    paper_table3: tuple[dict[str, Any], ...] = PAPER_TABLE3


Identifier = Callable[[Any], Mapping[str, Mapping[str, Any] | str]]
"""A function from a log to ``{agent: model dict, or the failure reason}``."""


def _search_rows(model: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The model's search rows, one per (l, n), as in the paper's Tables 1-2.

    The paired search (NOTES 11) evaluates an l on several window sets
    (``windows``); per l this keeps one set: the one holding the selected row,
    else the l's own windows (``valid@l=<l>``), else the first listed.
    """
    search = list(model.get("search", []))
    chosen: dict[int, Any] = {}
    for r in search:
        if r.get("selected"):
            chosen[int(r["l"])] = r.get("windows")
    for r in search:
        lag = int(r["l"])
        if lag not in chosen and r.get("windows") == f"valid@l={lag}":
            chosen[lag] = r.get("windows")
    for r in search:
        chosen.setdefault(int(r["l"]), r.get("windows"))
    rows = []
    for r in search:
        if r.get("windows") != chosen[int(r["l"])]:
            continue
        row = {"agent": model["agent"], "l": int(r["l"]), "n": int(r["n"]),
               "log_det_R": float(r["log_det_R"]), "aic": float(r["aic"]),
               "selected": bool(r.get("selected", False))}
        if "n_windows" in r:
            row["n_windows"] = int(r["n_windows"])
        rows.append(row)
    return sorted(rows, key=lambda r: (r["l"], r["n"]))


def _row(rows: Sequence[Mapping[str, Any]], strategy: str, agent: str) -> Mapping[str, Any] | None:
    for r in rows:
        if r["strategy"] == strategy and r["agent"] == agent:
            return r
    return None


def _fmt_lp(r: Mapping[str, Any]) -> str:
    return f"l={r['l']}, n/p={r['n_over_p']:.2f}"


def _detail(bad: Sequence[str], good: Sequence[str]) -> str:
    """The failures first, then what passed."""
    if not bad:
        return "; ".join(good)
    return "; ".join(bad) + (f" -- as expected: {'; '.join(good)}" if good else "")


def _why_not_l1(model: Mapping[str, Any] | None) -> str:
    """Why the search left l = 1: its smallest log|R| against the threshold."""
    rows = [r for r in (model or {}).get("search", []) if int(r["l"]) == 1]
    if not rows:
        return ""
    best = min(rows, key=lambda r: float(r["log_det_R"]))
    threshold = float((model or {}).get("options", {}).get("threshold", 0.0))
    return (f" [at l=1 the smallest log|R| is {float(best['log_det_R']):.2f} (n={best['n']})"
            f", not below the threshold {threshold:g}]")


def check_expectations(
    classification: Sequence[Mapping[str, Any]],
    models: Mapping[tuple[str, str], Mapping[str, Any]] | None = None,
) -> list[Expectation]:
    """Check issue 5's expectations on the classification rows of the four logs.

    The rows need ``strategy``, ``agent``, ``l``, ``n_over_p``, ``class``,
    ``prototype``, ``distance`` and ``predictability``.  An agent missing from
    a log (not identified) makes the expectation that needs it not met, saying
    so.  With ``models`` (``(strategy, agent) -> model dict``), an agent not at
    l = 1 where expected gets the reason from its search table.
    """
    out: list[Expectation] = []
    models = models or {}

    def agents_at(names: Sequence[str], test: Callable[[Mapping[str, Any]], bool],
                  what: str, strategies: Sequence[str] = STRATEGIES) -> Expectation:
        bad, seen = [], []
        for s in strategies:
            for a in names:
                r = _row(classification, s, a)
                if r is None:
                    bad.append(f"{a} ({s} log): not identified")
                    continue
                if test(r):
                    seen.append(f"{a}/{s}: {_fmt_lp(r)}")
                else:
                    why = _why_not_l1(models.get((s, a))) if "l = 1" in what else ""
                    bad.append(f"{a} ({s} log): {_fmt_lp(r)}{why}")
        return Expectation(what, not bad, _detail(bad, seen))

    out.append(agents_at(["goal", "line"], lambda r: r["l"] == 1, "goal and line at l = 1"))
    out.append(agents_at(["agent"], lambda r: r["l"] == 1, "stationary opponent at l = 1",
                         strategies=["stationary"]))
    out.append(agents_at(["ball"], lambda r: r["l"] >= 2, "ball at l >= 2"))
    still = _row(classification, "stationary", "agent")
    movers = ["random", "forward-left", "forward-right"]
    bad, seen = [], []
    for s in movers:
        r = _row(classification, s, "agent")
        if r is None or still is None:
            bad.append(f"{s}: not identified" if r is None
                       else "stationary opponent: not identified")
            continue
        if r["l"] >= 2 and r["n_over_p"] > still["n_over_p"]:
            seen.append(f"{s}: {_fmt_lp(r)}")
        else:
            bad.append(f"{s}: {_fmt_lp(r)}")
    ref = "" if still is None else f" (stationary opponent: {_fmt_lp(still)})"
    out.append(Expectation(
        "moving opponents at l >= 2 with n/p above the stationary one's", not bad,
        _detail(bad, seen) + ref))
    rw = _row(classification, "random", "agent")
    fl = [_row(classification, s, "agent") for s in ("forward-left", "forward-right")]
    name = (f"random walk far less predictable than forward-left/right "
            f"(>= {FAR_LESS_PREDICTABLE_DB:g} dB lower)")
    if rw is None or any(r is None for r in fl) or rw.get("predictability") is None or any(
        r is not None and r.get("predictability") is None for r in fl
    ):
        out.append(Expectation(name, False, "a mover or its predictability is missing"))
    else:
        pr = float(rw["predictability"])
        pf = [float(r["predictability"]) for r in fl if r is not None]
        gap = min(pf) - pr
        detail = (f"random {pr:.1f} dB, forward-left {pf[0]:.1f} dB, forward-right {pf[1]:.1f} dB;"
                  f" gap {gap:.1f} dB")
        key = "prediction_error.y.agent.m1x"
        if key in rw and all(r is not None and key in r for r in fl):
            detail += (f" (marker 1 x RMS error: random {rw[key]:.2f}, forward-left "
                       f"{fl[0][key]:.2f}, forward-right {fl[1][key]:.2f})")  # type: ignore[index]
        met = gap >= FAR_LESS_PREDICTABLE_DB
        out.append(Expectation(name, met, detail))
    expected = {"goal": "stationary", "line": "stationary", "ball": "passive"}
    bad, n_checked = [], 0
    for r in classification:
        want = expected.get(r["agent"])
        if r["agent"] == "agent":
            want = "stationary" if r["strategy"] == "stationary" else "active"
        if want is None:
            continue
        n_checked += 1
        if r["class"] != want:
            near = (f" (nearest: {r['prototype']}, d={r['distance']:.2f})"
                    if "prototype" in r else "")
            bad.append(f"{r['agent']} ({r['strategy']} log): {r['class']}{near}, paper {want}")
    out.append(Expectation(
        "classes as in the paper (goal, line, stationary opponent: stationary; ball: passive; "
        "movers: active)", not bad,
        "; ".join(bad) if bad else f"all {n_checked} agents"))
    return out


def reproduce_tables(
    *,
    steps: int = 10_000,
    episodes: int = 5,
    seed: int = 0,
    strategies: Sequence[str] = STRATEGIES,
    plot_path: str | Path | None = None,
    mover_threshold_db: float = MOVER_THRESHOLD_DB,
    simulate: Callable[[str, int, int, int], Any] | None = None,
    identify: Identifier | None = None,
    overrides: Sequence[str] = (),
) -> Reproduction:
    """Simulate, identify and classify; return our Tables 1-3 beside the paper's.

    Parameters
    ----------
    steps : int
        Steps of each ``explore`` log, in all.
    episodes : int
        Episodes of each log (``steps // episodes`` steps each).  The
        defaults (10 000 steps, 5 episodes, seed 0) are those of
        ``sample_data/`` (``cvatool.sim.sample_data``), so the tables are
        those of the sample logs.
    seed : int
        Seed of every log (as in ``sample_data/``).
    strategies : sequence of str
        Opponent strategies, a subset of :data:`STRATEGIES` (the fast smoke
        test uses fewer steps; Table 1-2 come from the first strategy's log).
    plot_path : str or Path, optional
        Where to draw the classification space (all agents of all logs).
    mover_threshold_db : float
        As in :func:`cvatool.classify.classify_model`.
    overrides : sequence of str
        Simulator settings ``key=value`` (as ``cvatool sim --set``) for every
        log, e.g. ``robot.steer_deg=5``; recorded in the result's settings.
    simulate, identify : callable, optional
        Replace the simulator ``(strategy, steps, seed, episodes) -> Log`` or the
        identification ``log -> {agent: model dict | failure reason}`` (tests).

    Returns
    -------
    Reproduction
    """
    simulate = simulate or functools.partial(_simulate, overrides=tuple(overrides))
    identify = identify or _identify
    classification: list[dict[str, Any]] = []
    models: dict[tuple[str, str], Mapping[str, Any]] = {}
    failures: list[str] = []
    for strategy in strategies:
        log = simulate(strategy, steps, seed, episodes)
        for agent, model in identify(log).items():
            if isinstance(model, str):
                failures.append(f"{agent} ({strategy} log): {model}")
                continue
            models[(strategy, agent)] = model
            row = classify_model(model, DEFAULT_PROTOTYPES, mover_threshold_db=mover_threshold_db)
            row = {"strategy": strategy, **row}
            classification.append(row)
    first = strategies[0]
    table1: list[dict[str, Any]] = []
    for agent in ("line", "goal"):
        m = models.get((first, agent))
        if m is not None:
            # The paper's l (1), and our selected l when it differs.
            table1 += [r for r in _search_rows(m) if r["l"] in (1, int(m["l"]))]
    ball = models.get((first, "ball"))
    table2 = _search_rows(ball) if ball is not None else []
    table3 = []
    for strategy in strategies:
        r = _row(classification, strategy, "agent")
        if r is not None:
            keep = ("strategy", "l", "n", "n_over_p", "predictability", "log_det_R", "class",
                    "mover")
            # The paper's Figure 6 shows the prediction error of marker 1's x.
            table3.append({**{k: r[k] for k in keep},
                           "rms_m1x": r.get("prediction_error.y.agent.m1x")})
    plot = None
    if plot_path is not None and classification:
        from .classify.plot import plot_classification

        labelled = [{**r, "label": _plot_label(r)} for r in classification]
        plot = plot_classification(labelled, plot_path, DEFAULT_PROTOTYPES,
                                   title="Classification space (n/p, l): simulated explore logs")
    return Reproduction(
        table1=table1, table2=table2, table3=table3, classification=classification,
        expectations=check_expectations(classification, models), failures=failures,
        settings={"steps": steps, "episodes": episodes, "seed": seed, "set": list(overrides),
                  "strategies": list(strategies),
                  "log_tables_from": first, "mover_threshold_db": mover_threshold_db},
        plot=plot,
    )


def _plot_label(row: Mapping[str, Any]) -> str:
    if row["agent"] == "agent":
        return f"opponent ({STRATEGY_LABELS.get(row['strategy'], row['strategy'])})"
    return str(row["agent"])


def _simulate(strategy: str, steps: int, seed: int, episodes: int,
              overrides: tuple[str, ...] = ()) -> Any:
    from . import sim

    per_episode = max(1, steps // episodes)
    settings = sim.Settings().with_overrides(list(overrides))
    return sim.run(task="explore", opponent=strategy, episodes=episodes, steps=per_episode,
                   seed=seed, settings=settings)


def _identify(log: Any) -> dict[str, Mapping[str, Any] | str]:
    from .errors import IdentificationError
    from .ident.agents import identify_log
    from .ident.model import Model

    out: dict[str, Mapping[str, Any] | str] = {}
    for agent, result in identify_log(log).items():
        if isinstance(result, IdentificationError):
            out[agent] = result.problem
        else:
            model = Model.from_identification(result, agent, log.inputs, log.outputs(agent),
                                              source=log.source)
            out[agent] = model.to_dict()
    return out


# --- side by side with the paper --------------------------------------------------------------

def _mark(selected: Any) -> str:
    return "*" if selected else ""


def _beside(ours: Sequence[Mapping[str, Any]], paper: Sequence[Mapping[str, Any]],
            keys: tuple[str, ...]) -> list[dict[str, Any]]:
    index_o = {tuple(r[k] for k in keys): r for r in ours}
    index_p = {tuple(r[k] for k in keys): r for r in paper}
    out = []
    for key in sorted(set(index_o) | set(index_p)):
        o, p = index_o.get(key), index_p.get(key)
        row: dict[str, Any] = dict(zip(keys, key, strict=True))
        row.update({
            "log_det_R": None if o is None else o["log_det_R"],
            "aic": None if o is None else o["aic"],
            "selected": _mark(o and o["selected"]),
            "n_windows": None if o is None else o.get("n_windows"),
            "paper_log_det_R": None if p is None else p["log_det_R"],
            "paper_aic": None if p is None else p["aic"],
            "paper_selected": _mark(p and p["selected"]),
        })
        out.append(row)
    return out


def table1_beside_paper(rep: Reproduction) -> list[dict[str, Any]]:
    """Table 1 rows keyed by (agent, l, n), ours beside the paper's (line first, then goal)."""
    rows = _beside(rep.table1, rep.paper_table1, ("agent", "l", "n"))
    order = {"line": 0, "goal": 1}
    return sorted(rows, key=lambda r: (order.get(r["agent"], 2), r["l"], r["n"]))


def table2_beside_paper(rep: Reproduction) -> list[dict[str, Any]]:
    """Table 2 rows keyed by (l, n), ours beside the paper's."""
    return _beside(rep.table2, rep.paper_table2, ("l", "n"))


def table3_beside_paper(rep: Reproduction) -> list[dict[str, Any]]:
    """Table 3 by strategy, ours beside the paper's.

    Ours: l, n, n/p, predictability, m1x RMS error, class, mover; the paper's: l, n.
    """
    ours = {r["strategy"]: r for r in rep.table3}
    out = []
    for p in rep.paper_table3:
        o = ours.get(p["strategy"], {})
        out.append({"strategy": STRATEGY_LABELS[p["strategy"]], "l": o.get("l"), "n": o.get("n"),
                    "n_over_p": o.get("n_over_p"), "predictability": o.get("predictability"),
                    "rms_m1x": o.get("rms_m1x"), "class": o.get("class"), "mover": o.get("mover"),
                    "paper_l": p["l"], "paper_n": p["n"]})
    return out

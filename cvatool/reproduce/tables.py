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
* the classification rows of every agent of every log, and the four checks
  of the pattern (:mod:`cvatool.reproduce.expectations`,
  docs/notes.md, note 14), each met or not with the numbers that decide it
  (for an l missed, what the search saw: :func:`cvatool.ident.profile.l_profile`).

:func:`reproduce_tables` runs one seed; :func:`reproduce_seeds` runs several
(by default 0-3, as the issue counts the checks) and counts, per check, the
seeds that meet it; ``table*_seeds`` put every seed's numbers beside the
paper's.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..classify import DEFAULT_PROTOTYPES, MOVER_THRESHOLD_DB, classify_model
from ..ident.model import Identification
from .expectations import CHECKS, SEEDS_NEEDED, Expectation, check_expectations, row_of
from .paper import (
    FAR_LESS_PREDICTABLE_DB,
    PAPER_TABLE1,
    PAPER_TABLE2,
    PAPER_TABLE3,
    STRATEGIES,
    STRATEGY_LABELS,
)

__all__ = [
    "CHECKS",
    "FAR_LESS_PREDICTABLE_DB",
    "PAPER_TABLE1",
    "PAPER_TABLE2",
    "PAPER_TABLE3",
    "SEEDS_NEEDED",
    "STRATEGIES",
    "Expectation",
    "Reproduction",
    "check_expectations",
    "reproduce_tables",
]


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
        The four checks (docs/notes.md, note 14) on this seed, met or not.
    profiles : dict
        ``(strategy, agent) -> l_profile rows`` (empty with a replaced identify).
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
    profiles: dict[tuple[str, str], list[dict[str, Any]]] = field(default_factory=dict)
    paper_table1: tuple[dict[str, Any], ...] = PAPER_TABLE1
    paper_table2: tuple[dict[str, Any], ...] = PAPER_TABLE2
    paper_table3: tuple[dict[str, Any], ...] = PAPER_TABLE3


Identifier = Callable[[Any], Mapping[str, Identification | str]]
"""A function from a log to ``{agent: its model, or the failure reason}``."""
Profiler = Callable[[Any], Mapping[str, list[dict[str, Any]]]]
"""A function from a log to ``{agent: its l profile}`` (:func:`cvatool.ident.profile.l_profile`)."""


def _search_rows(model: Identification) -> list[dict[str, Any]]:
    """The model's search rows, one per (l, n), as in the paper's Tables 1-2.

    The paired search (docs/notes.md, note 11) evaluates an l on several window sets
    (``windows``); per l this keeps one set: the one holding the selected row,
    else the l's own windows (``valid@l=<l>``), else the first listed.
    """
    search = model.search
    chosen: dict[int, str | None] = {}
    for r in search:
        if r.selected:
            chosen[r.l] = r.windows
    for r in search:
        if r.l not in chosen and r.windows == f"valid@l={r.l}":
            chosen[r.l] = r.windows
    for r in search:
        chosen.setdefault(r.l, r.windows)
    rows = []
    for r in search:
        if r.windows != chosen[r.l]:
            continue
        row: dict[str, Any] = {
            "agent": model.agent,
            "l": r.l,
            "n": r.n,
            "log_det_R": float(r.log_det_R),
            "aic": float(r.aic),
            "selected": r.selected,
        }
        if r.n_windows is not None:
            row["n_windows"] = r.n_windows
        rows.append(row)
    return sorted(rows, key=lambda r: (r["l"], r["n"]))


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
    profile: Profiler | None = None,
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
        identification ``log -> {agent: model | failure reason}`` (tests).
    profile : callable, optional
        ``log -> {agent: l profile}`` for the checks' reasons; by default the
        search's own (:func:`cvatool.ident.profile.l_profile`) when ``identify``
        is not replaced, else none.

    Returns
    -------
    Reproduction
    """
    simulate = simulate or functools.partial(_simulate, overrides=tuple(overrides))
    if identify is None:
        identify, profile = _identify, profile or _profile
    profiles: dict[tuple[str, str], list[dict[str, Any]]] = {}
    classification: list[dict[str, Any]] = []
    models: dict[tuple[str, str], Identification] = {}
    failures: list[str] = []
    for strategy in strategies:
        log = simulate(strategy, steps, seed, episodes)
        if profile is not None:
            profiles.update({(strategy, a): rows for a, rows in profile(log).items()})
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
            table1 += [r for r in _search_rows(m) if r["l"] in (1, m.l)]
    ball = models.get((first, "ball"))
    table2 = _search_rows(ball) if ball is not None else []
    table3 = []
    for strategy in strategies:
        r = row_of(classification, strategy, "agent")
        if r is not None:
            keep = (
                "strategy",
                "l",
                "n",
                "n_over_p",
                "predictability",
                "log_det_R",
                "class",
                "mover",
            )
            # The paper's Figure 6 shows the prediction error of marker 1's x.
            table3.append(
                {**{k: r[k] for k in keep}, "rms_m1x": r.get("prediction_error.y.agent.m1x")}
            )
    plot = None
    if plot_path is not None and classification:
        from ..classify.plot import plot_classification

        labelled = [{**r, "label": _plot_label(r)} for r in classification]
        plot = plot_classification(
            labelled,
            plot_path,
            DEFAULT_PROTOTYPES,
            title="Classification space (n/p, l): simulated explore logs",
        )
    return Reproduction(
        table1=table1,
        table2=table2,
        table3=table3,
        classification=classification,
        expectations=check_expectations(classification, profiles),
        failures=failures,
        settings={
            "steps": steps,
            "episodes": episodes,
            "seed": seed,
            "set": list(overrides),
            "strategies": list(strategies),
            "log_tables_from": first,
            "mover_threshold_db": mover_threshold_db,
        },
        plot=plot,
        profiles=profiles,
    )


def _plot_label(row: Mapping[str, Any]) -> str:
    if row["agent"] == "agent":
        return f"opponent ({STRATEGY_LABELS.get(row['strategy'], row['strategy'])})"
    return str(row["agent"])


def _simulate(
    strategy: str, steps: int, seed: int, episodes: int, overrides: tuple[str, ...] = ()
) -> Any:
    from .. import sim

    per_episode = max(1, steps // episodes)
    settings = sim.Settings().with_overrides(list(overrides))
    return sim.run(
        task="explore",
        opponent=strategy,
        episodes=episodes,
        steps=per_episode,
        seed=seed,
        settings=settings,
    )


def _profile(log: Any) -> dict[str, list[dict[str, Any]]]:
    from ..ident.agents import accumulate_agents, log_chunks
    from ..ident.options import SearchOptions
    from ..ident.profile import l_profile

    opts = SearchOptions()
    acc = accumulate_agents(log_chunks(log), None, None, *opts.horizons())
    return {
        a: l_profile(st, opts, agent=a, inputs=acc.inputs, outputs=acc.outputs[a])
        for a, st in acc.stats.items()
    }


def _identify(log: Any) -> dict[str, Identification | str]:
    from ..jobs.pipeline import identify_path

    return {
        a.agent: a.model if a.model is not None else str(a.problem)
        for a in identify_path(log).agents
    }


# --- side by side with the paper --------------------------------------------------------------


def _mark(selected: Any) -> str:
    return "*" if selected else ""


def _beside(
    ours: Sequence[Mapping[str, Any]], paper: Sequence[Mapping[str, Any]], keys: tuple[str, ...]
) -> list[dict[str, Any]]:
    index_o = {tuple(r[k] for k in keys): r for r in ours}
    index_p = {tuple(r[k] for k in keys): r for r in paper}
    out = []
    for key in sorted(set(index_o) | set(index_p)):
        o, p = index_o.get(key), index_p.get(key)
        row: dict[str, Any] = dict(zip(keys, key, strict=True))
        row.update(
            {
                "log_det_R": None if o is None else o["log_det_R"],
                "aic": None if o is None else o["aic"],
                "selected": _mark(o and o["selected"]),
                "n_windows": None if o is None else o.get("n_windows"),
                "paper_log_det_R": None if p is None else p["log_det_R"],
                "paper_aic": None if p is None else p["aic"],
                "paper_selected": _mark(p and p["selected"]),
            }
        )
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
        out.append(
            {
                "strategy": STRATEGY_LABELS[p["strategy"]],
                "l": o.get("l"),
                "n": o.get("n"),
                "n_over_p": o.get("n_over_p"),
                "predictability": o.get("predictability"),
                "rms_m1x": o.get("rms_m1x"),
                "class": o.get("class"),
                "mover": o.get("mover"),
                "paper_l": p["l"],
                "paper_n": p["n"],
            }
        )
    return out

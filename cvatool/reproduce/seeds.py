"""Tables 1-3 over several seeds beside the paper's, with each check's count.

``make reproduce-tables`` runs it for seeds 0-3.

Each check of :mod:`cvatool.reproduce.expectations` is to hold in at least 3
of 4 seeds (docs/notes.md, note 14).  :func:`reproduce_seeds` runs
:func:`cvatool.reproduce.tables.reproduce_tables` for each seed (by default
0-3) and counts the seeds meeting each check; :func:`table1_seeds`,
:func:`table2_seeds` and :func:`table3_seeds` give one row per (agent, l, n)
or strategy with the paper's numbers and every seed's beside them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .expectations import SEEDS_NEEDED, count_met
from .paper import PAPER_TABLE1, PAPER_TABLE2, PAPER_TABLE3, STRATEGY_LABELS
from .tables import Reproduction, _plot_label, reproduce_tables

__all__ = [
    "DEFAULT_SEEDS",
    "SeedsReproduction",
    "needed",
    "reproduce_seeds",
    "table1_seeds",
    "table2_seeds",
    "table3_seeds",
]

DEFAULT_SEEDS: tuple[int, ...] = (0, 1, 2, 3)
"""The seeds the checks are counted over (docs/notes.md, note 14)."""


def needed(n_seeds: int) -> int:
    """Seeds a check must hold in: 3 of 4 (docs/notes.md, note 14), or that share of n."""
    return max(1, math.ceil(SEEDS_NEEDED / 4 * n_seeds))


@dataclass(frozen=True)
class SeedsReproduction:
    """One :class:`~cvatool.reproduce.tables.Reproduction` per seed, and the checks' counts.

    Attributes
    ----------
    seeds : tuple of int
    runs : tuple of Reproduction
        In the order of ``seeds``.
    counts : list of (check, seeds met, seeds)
    settings : dict
        The first run's settings, with ``seeds``.
    plot : object or None
        :class:`cvatool.classify.plot.PlotData` of every seed's agents.
    """

    seeds: tuple[int, ...]
    runs: tuple[Reproduction, ...]
    counts: list[tuple[str, int, int]]
    settings: dict[str, Any] = field(default_factory=dict)
    plot: Any = None

    @property
    def passed(self) -> list[bool]:
        """Whether each check holds in enough seeds (:func:`needed`)."""
        return [met >= needed(total) for _, met, total in self.counts]


def reproduce_seeds(
    seeds: Sequence[int] = DEFAULT_SEEDS, *, plot_path: str | Path | None = None, **kw: Any
) -> SeedsReproduction:
    """Run :func:`~cvatool.reproduce.tables.reproduce_tables` for every seed and count the checks.

    ``kw`` goes to each run (``steps``, ``episodes``, ``overrides``, ...); the
    plot, when asked for, shows every seed's agents in one plane.
    """
    runs = tuple(reproduce_tables(seed=s, **kw) for s in seeds)
    plot = None
    rows = [{**r, "label": _plot_label(r)} for run in runs for r in run.classification]
    if plot_path is not None and rows:
        from ..classify import DEFAULT_PROTOTYPES
        from ..classify.plot import plot_classification

        which = ("seed " if len(seeds) == 1 else "seeds ") + ", ".join(str(s) for s in seeds)
        plot = plot_classification(
            rows,
            plot_path,
            DEFAULT_PROTOTYPES,
            title=f"Classification space (n/p, l): explore logs, {which}",
        )
    settings = {**(runs[0].settings if runs else {}), "seeds": list(seeds)}
    settings.pop("seed", None)
    return SeedsReproduction(
        tuple(seeds), runs, count_met([r.expectations for r in runs]), settings, plot
    )


def _cell(row: Mapping[str, Any] | None) -> str | None:
    if row is None:
        return None
    return f"{row['log_det_R']:.2f}" + ("*" if row["selected"] else "")


def _beside(
    rep: SeedsReproduction,
    paper: Sequence[Mapping[str, Any]],
    keys: tuple[str, ...],
    ours: Sequence[Sequence[Mapping[str, Any]]],
) -> list[dict[str, Any]]:
    index_p = {tuple(r[k] for k in keys): r for r in paper}
    index_o = [{tuple(r[k] for k in keys): r for r in rows} for rows in ours]
    out = []
    for key in sorted(set(index_p).union(*index_o)):
        p = index_p.get(key)
        row: dict[str, Any] = dict(zip(keys, key, strict=True))
        row["paper"] = (
            None if p is None else (f"{p['log_det_R']:.3g}" + ("*" if p["selected"] else ""))
        )
        for seed, idx in zip(rep.seeds, index_o, strict=True):
            row[f"seed {seed}"] = _cell(idx.get(key))
        out.append(row)
    return out


def table1_seeds(rep: SeedsReproduction) -> list[dict[str, Any]]:
    """Table 1 (line, goal): log|R| per (agent, l, n), ``*`` = selected, paper's and each seed's.

    Each seed's rows are at l = 1 and at its selected l, from its stationary log.
    """
    rows = _beside(rep, PAPER_TABLE1, ("agent", "l", "n"), [r.table1 for r in rep.runs])
    order = {"line": 0, "goal": 1}
    return sorted(rows, key=lambda r: (order.get(r["agent"], 2), r["l"], r["n"]))


def table2_seeds(rep: SeedsReproduction) -> list[dict[str, Any]]:
    """Table 2 (ball): log|R| per (l, n), ``*`` = selected, the paper's and each seed's."""
    return _beside(rep, PAPER_TABLE2, ("l", "n"), [r.table2 for r in rep.runs])


def table3_seeds(rep: SeedsReproduction) -> list[dict[str, Any]]:
    """Table 3 (opponent): the paper's (l, n) and each seed's ``l,n class predictability``."""
    out = []
    for p in PAPER_TABLE3:
        row: dict[str, Any] = {
            "strategy": STRATEGY_LABELS[p["strategy"]],
            "paper": f"{p['l']},{p['n']}",
        }
        for seed, run in zip(rep.seeds, rep.runs, strict=True):
            o = next((r for r in run.table3 if r["strategy"] == p["strategy"]), None)
            row[f"seed {seed}"] = (
                None
                if o is None
                else (
                    f"{o['l']},{o['n']} {str(o['class'])[0]} "
                    + ("-" if o["predictability"] is None else f"{o['predictability']:.0f}dB")
                )
            )
        out.append(row)
    return out

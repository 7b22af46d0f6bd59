"""The checks of the Tables 1-3 pattern, on one seed's classification rows.

As docs/notes.md, note 14 states them, each on the four logs of
one seed (one per opponent strategy), each to hold in at least
:data:`SEEDS_NEEDED` of 4 seeds:

1. goal and line (in all four logs) and the stationary opponent at l = 1, class stationary;
2. the ball (in all four logs) at l = 2, class passive;
3. the random, forward-left and forward-right opponents at l >= 3, with n/p
   above the stationary opponent's, class active;
4. the random walk at least :data:`GAP_DB` (6 dB) less predictable than both
   circlers (classify's predictability).

Each :class:`Expectation` is met or not with the numbers that decide it; a
miss of the l of an agent says what its search saw (:func:`why_l`, from the
profile of :func:`cvatool.ident.profile.l_profile` when given).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from .paper import STRATEGIES

__all__ = [
    "CHECKS",
    "GAP_DB",
    "SEEDS_NEEDED",
    "SHORT_NAMES",
    "Expectation",
    "check_expectations",
    "count_met",
    "row_of",
    "why_l",
]

GAP_DB = 6.0
"""Check 4: the random walk's predictability at least this far below both circlers'."""
SEEDS_NEEDED = 3
"""Each check is to hold in at least this many of 4 seeds (docs/notes.md, note 14)."""
CHECKS: tuple[str, ...] = (
    "goal, line (all logs) and stationary opponent at l = 1, stationary",
    "ball (all logs) at l = 2, passive",
    "random, forward-left, forward-right at l >= 3, n/p above the stationary one's, active",
    f"random walk >= {GAP_DB:g} dB less predictable than both circlers",
)
"""The checks' names, in order."""
SHORT_NAMES: tuple[str, ...] = (
    "C1 goal, line, stationary opp. at l = 1",
    "C2 ball at l = 2",
    "C3 movers at l >= 3, active",
    f"C4 random walk >= {GAP_DB:g} dB below",
)
"""Short names of the checks for narrow tables (C1-C4, as docs/reproduction-variants.md)."""
SHORT = {"stationary": "st", "random": "rw", "forward-left": "fl", "forward-right": "fr"}

Profiles = Mapping[tuple[str, str], Sequence[Mapping[str, Any]]]
"""``(strategy, agent) -> [{l, lw, min_log_det_R, best_n, drop}, ...]`` (see :func:`why_l`)."""


@dataclass(frozen=True)
class Expectation:
    """One check on one seed: met or not, with the numbers that decide it."""

    name: str
    met: bool
    detail: str


def row_of(
    rows: Sequence[Mapping[str, Any]], strategy: str, agent: str
) -> Mapping[str, Any] | None:
    """The classification row of ``agent`` in the ``strategy`` log, or None."""
    for r in rows:
        if r["strategy"] == strategy and r["agent"] == agent:
            return r
    return None


def _cell(r: Mapping[str, Any]) -> str:
    return f"(l={r['l']}, n={r['n']}, {r['class']})"


def why_l(profile: Sequence[Mapping[str, Any]] | None, threshold: float = 0.0) -> str:
    """What the search saw: the smallest log|R| at each l and its fall to l + 1.

    ``profile`` rows are per l: ``min_log_det_R`` (over n, on the windows
    valid at l + 1, as the paired search compares them), ``best_n`` (AIC) and
    ``drop`` (the fall of the smallest log|R| from l to l + 1 on those windows).
    """
    if not profile:
        return ""
    parts = []
    for p in profile[:3]:
        drop = p.get("drop")
        parts.append(
            f"l={p['l']}: {p['min_log_det_R']:.2f}" + ("" if drop is None else f" (-{drop:.2f})")
        )
    first = next((p["l"] for p in profile if p["min_log_det_R"] < threshold), None)
    where = f"first below {threshold:g} at l={first}" if first else f"never below {threshold:g}"
    return f" [min log|R| {', '.join(parts)}; {where}]"


def check_expectations(
    rows: Sequence[Mapping[str, Any]], profiles: Profiles | None = None
) -> list[Expectation]:
    """The four checks (docs/notes.md, note 14) on one seed's classification rows.

    The rows need ``strategy``, ``agent``, ``l``, ``n``, ``n_over_p``, ``class``
    and ``predictability``.  An agent missing from a log (not identified) makes
    the check that needs it not met, saying so.
    """
    profiles = profiles or {}
    out: list[Expectation] = []

    def miss(s: str, a: str, r: Mapping[str, Any] | None) -> str:
        if r is None:
            return f"{a}/{SHORT.get(s, s)}: not identified"
        return f"{a}/{SHORT.get(s, s)} {_cell(r)}{why_l(profiles.get((s, a)))}"

    bad, good = [], []
    wanted = [(s, a) for s in STRATEGIES for a in ("goal", "line")] + [("stationary", "agent")]
    for s, a in wanted:
        r = row_of(rows, s, a)
        if r is None or r["l"] != 1 or r["class"] != "stationary":
            bad.append(miss(s, a, r))
        else:
            good.append(f"{a}/{SHORT[s]}")
    out.append(
        Expectation(CHECKS[0], not bad, "; ".join(bad) if bad else f"all {len(good)} at l = 1")
    )

    bad = []
    for s in STRATEGIES:
        r = row_of(rows, s, "ball")
        if r is None or r["l"] != 2 or r["class"] != "passive":
            bad.append(miss(s, "ball", r))
    out.append(
        Expectation(CHECKS[1], not bad, "; ".join(bad) if bad else "ball at l = 2 in all 4 logs")
    )

    still = row_of(rows, "stationary", "agent")
    bad, good = [], []
    for s in STRATEGIES[1:]:
        r = row_of(rows, s, "agent")
        if r is None or still is None:
            bad.append(miss(s, "agent", r) if r is None else "stationary opponent: not identified")
        elif r["l"] < 3 or r["n_over_p"] <= still["n_over_p"] or r["class"] != "active":
            bad.append(miss(s, "agent", r))
        else:
            good.append(f"{SHORT[s]} {_cell(r)}")
    ref = "" if still is None else f" (stationary opponent n/p {still['n_over_p']:.2f})"
    out.append(Expectation(CHECKS[2], not bad, ("; ".join(bad) if bad else ", ".join(good)) + ref))

    rw = row_of(rows, "random", "agent")
    circ = [row_of(rows, s, "agent") for s in ("forward-left", "forward-right")]
    if (
        rw is None
        or rw.get("predictability") is None
        or any(r is None or r.get("predictability") is None for r in circ)
    ):
        out.append(Expectation(CHECKS[3], False, "a mover or its predictability is missing"))
    else:
        pr = float(rw["predictability"])
        pf = [float(r["predictability"]) for r in circ if r is not None]
        gap = min(pf) - pr
        out.append(
            Expectation(
                CHECKS[3],
                gap >= GAP_DB,
                f"gap {gap:.1f} dB (random {pr:.1f}, forward-left {pf[0]:.1f}, "
                f"forward-right {pf[1]:.1f} dB)",
            )
        )
    return out


def count_met(per_seed: Sequence[Sequence[Expectation]]) -> list[tuple[str, int, int]]:
    """``(check, seeds met, seeds)`` for each check over the seeds' results."""
    return [
        (name, sum(1 for exp in per_seed if exp[i].met), len(per_seed))
        for i, name in enumerate(CHECKS)
    ]

"""The reproduction's expectations (docs/notes.md, note 14), checked on our classification rows.

Each :class:`Expectation` is met or not, with the numbers that decide it:
goal and line at l = 1, the stationary opponent at l = 1, the ball at
l >= 2, the moving opponents above the stationary one in n/p, the random walk
far less predictable than forward-left/right, and the paper's classes.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ..ident.model import Identification
from .paper import FAR_LESS_PREDICTABLE_DB, STRATEGIES

__all__ = ["Expectation", "check_expectations", "row_of"]


@dataclass(frozen=True)
class Expectation:
    """One expectation of the reproduction, checked on our numbers."""

    name: str
    met: bool
    detail: str


def row_of(rows: Sequence[Mapping[str, Any]], strategy: str,
           agent: str) -> Mapping[str, Any] | None:
    """The classification row of ``agent`` in the ``strategy`` log, or None."""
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


def _why_not_l1(model: Identification | None) -> str:
    """Why the search left l = 1: its smallest log|R| against the threshold."""
    rows = [r for r in (model.search if model is not None else ()) if r.l == 1]
    if not rows or model is None:
        return ""
    best = min(rows, key=lambda r: r.log_det_R)
    threshold = model.options.threshold if model.options is not None else 0.0
    return (f" [at l=1 the smallest log|R| is {best.log_det_R:.2f} (n={best.n})"
            f", not below the threshold {threshold:g}]")


def check_expectations(
    classification: Sequence[Mapping[str, Any]],
    models: Mapping[tuple[str, str], Identification] | None = None,
) -> list[Expectation]:
    """Check the reproduction's expectations on the classification rows of the four logs.

    The rows need ``strategy``, ``agent``, ``l``, ``n_over_p``, ``class``,
    ``prototype``, ``distance`` and ``predictability``.  An agent missing from
    a log (not identified) makes the expectation that needs it not met, saying
    so.  With ``models`` (``(strategy, agent) -> model``), an agent not at
    l = 1 where expected gets the reason from its search table.
    """
    out: list[Expectation] = []
    models = models or {}

    def agents_at(names: Sequence[str], test: Callable[[Mapping[str, Any]], bool],
                  what: str, strategies: Sequence[str] = STRATEGIES) -> Expectation:
        bad, seen = [], []
        for s in strategies:
            for a in names:
                r = row_of(classification, s, a)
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
    still = row_of(classification, "stationary", "agent")
    movers = ["random", "forward-left", "forward-right"]
    bad, seen = [], []
    for s in movers:
        r = row_of(classification, s, "agent")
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
    rw = row_of(classification, "random", "agent")
    fl = [row_of(classification, s, "agent") for s in ("forward-left", "forward-right")]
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

"""What the l search sees: the smallest log|R| at each l, and its fall to l + 1.

A diagnostic beside the search (it decides nothing): for each usable l, on
the windows valid at ``l + 1`` (as the paired search compares l with l + 1,
docs/notes.md, note 11), the smallest log|R| over n, the AIC-best n, the top
of n's range, and how much the smallest log|R| falls from l to l + 1 on those
same windows (the gain of one more frame).  The reproduction of Tables 1-3
uses it to say why an agent's l is what it is.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from ..errors import IdentificationError
from .engine import _best, _check_data, _Engine
from .options import SearchOptions
from .windows import WindowStats

__all__ = ["l_profile"]


def l_profile(
    stats: WindowStats,
    options: SearchOptions | None = None,
    *,
    agent: str = "agent",
    inputs: Sequence[str] | None = None,
    outputs: Sequence[str] | None = None,
) -> list[dict[str, Any]]:
    """Per l: ``l, lw, min_log_det_R, best_n, top, drop`` (``drop`` None at the last l).

    Returns an empty list when the agent cannot be identified at all.
    """
    opts = options or SearchOptions()
    names_u = list(inputs) if inputs is not None else [f"u.{i}" for i in range(stats.m)]
    names_y = list(outputs) if outputs is not None else [f"y.{agent}.{i}" for i in range(stats.q)]
    e = _Engine(stats, opts, agent, names_u, names_y)
    out: list[dict[str, Any]] = []
    try:
        lags = _check_data(e, opts.lags())
        for pos, lag in enumerate(lags):
            lw = lags[pos + 1] if pos + 1 < len(lags) else lag
            t = e.table(lag, lw)
            low = min(r.log_det_R for r in t)
            drop = None
            if lw != lag:
                drop = low - min(r.log_det_R for r in e.table(lw, lw))
            out.append(
                {
                    "l": lag,
                    "lw": lw,
                    "min_log_det_R": low,
                    "best_n": _best(t),
                    "top": e.top(lag),
                    "drop": drop,
                }
            )
    except IdentificationError:
        pass
    return out

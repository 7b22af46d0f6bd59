"""The paper's published numbers, copied from its text (never computed here).

Tables 1-3 (the identified dimensions of the stationary agents, the ball and
the opponent) and Table 4 (success rates of shooting and passing), with the
opponent strategies of Table 3 under their ``--opponent`` names.
"""

from __future__ import annotations

from typing import Any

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
        ("line", 1, 3.78, 1632, False),
        ("line", 2, 0.12, 126, False),
        ("line", 3, -2.14, -800, True),
        ("line", 4, -2.93, -1104, False),
        ("goal", 1, 3.37, 1859, False),
        ("goal", 2, -0.001, 121, True),
        ("goal", 3, -2.30, -1052, False),
        ("goal", 4, -3.79, -1802, False),
        ("goal", 5, -4.17, -1978, False),
        ("goal", 6, -4.41, -2070, False),
    )
)
"""The paper's Table 1, "The dimension of stationary agent" (``selected`` = the paper's ``*``)."""

PAPER_TABLE2: tuple[dict[str, Any], ...] = tuple(
    {"agent": "ball", "l": lag, "n": n, "log_det_R": r, "aic": aic, "selected": s}
    for lag, n, r, aic, s in (
        (1, 1, 5.82, 1964, False),
        (1, 2, 1.91, 675, False),
        (2, 1, 5.13, 1725, False),
        (2, 2, 0.518, 209, False),
        (2, 3, 0.342, 163, False),
        (2, 4, 0.232, 138, True),
        (3, 1, 5.12, 1709, False),
        (3, 2, 0.414, 174, False),
        (3, 3, 0.187, 112, False),
        (3, 4, 5.08e-3, 64, False),
        (3, 5, 3.98e-3, 75, False),
        (3, 6, 2.00e-3, 87, False),
    )
)
"""The paper's Table 2, "The dimension of passive agent (ball)"."""

PAPER_TABLE3: tuple[dict[str, Any], ...] = (
    {"strategy": "stationary", "l": 1, "n": 3},
    {"strategy": "random", "l": 3, "n": 6},
    {"strategy": "forward-left", "l": 3, "n": 6},
    {"strategy": "forward-right", "l": 3, "n": 6},
)
"""The paper's Table 3, "The dimension of agent (other agent)"."""


PAPER_TABLE4 = {
    ("shoot", "current"): 0.102,
    ("shoot", "cva"): 0.785,
    ("pass", "current"): 0.098,
    ("pass", "cva"): 0.532,
}
"""Table 4 of the paper: success rates with the current position and the CVA state."""

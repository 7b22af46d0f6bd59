"""Reproductions of the paper's results on simulated data.

::

    paper         the paper's published Tables 1-4 (copied, never computed)
    tables        Tables 1-3 and Figure 1: simulate, identify, classify (make reproduce-tables)
    expectations  the checks on the classification rows (docs/notes.md, note 14)
    learning      Table 4: identify, learn online, evaluate (make reproduce-learning)
"""

from __future__ import annotations

__all__: list[str] = []

"""Reproductions of the paper's results on simulated data.

::

    paper         the paper's published Tables 1-4 (copied, never computed)
    tables        Tables 1-3 and Figure 1 of one seed: simulate, identify, classify
    expectations  the four checks on one seed's classification rows (docs/notes.md, note 14)
    seeds         Tables 1-3 over seeds 0-3 beside the paper's, each check's count
                  (make reproduce-tables)
    learning      Table 4: identify, learn online, evaluate (make reproduce-learning)
"""

from __future__ import annotations

__all__: list[str] = []

"""Identification: CVA with the paper's l/n search by AIC (paper Eqs. 1-7).

The pipeline, in module order::

    windows     the stacked window z(t), its index layout, the window-set moments
    accumulate  one streaming pass: per-class sums of z z^T (Toeplitz lag sums
    toeplitz      for the long clean runs, BLAS syrk for the rest)
    linalg      small dense helpers (inverse square roots, nested residuals)
    cva         canonical_fit: the SVD of Eq. 4 and the state matrix of Eq. 5
    aic         Theta by least squares (Eq. 2), R, AIC and lambda(n) (Eqs. 6-7)
    options     SearchOptions and the search table's rows
    engine      the search's memoised (l, window set) tables and degenerate-data checks
    procedure   the paper's step 2 (and the AIC grid): search(stats), identify(u, y)
    model       Identification / Model, Eq. 5 states and one-step predictions
    agents      every agent of a log in one pass: identify_log, identify_chunks
    predict     a model's one-step predictions over a log, and their errors

The names below are imported on first use.

Examples
--------
>>> import numpy as np
>>> from cvatool import ident
>>> rng = np.random.default_rng(0)
>>> u = rng.normal(size=(500, 1)); y = np.convolve(u[:, 0], [0, 1, .5])[:500, None]
>>> ident.identify(u, y + 0.1 * rng.normal(size=(500, 1)),
...                options=ident.SearchOptions(procedure="aic", l_max=2)).n
2
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import lazy_exports

if TYPE_CHECKING:
    from .agents import (
        AgentStats,
        accumulate_agents,
        identify_chunks,
        identify_log,
        search_agents,
    )
    from .cva import accumulate
    from .model import Identification, Model, estimate_states, past_states, predict
    from .options import SearchOptions, SearchRow
    from .procedure import identify, search
    from .windows import WindowStats

__all__ = [
    "AgentStats",
    "Identification",
    "Model",
    "SearchOptions",
    "SearchRow",
    "WindowStats",
    "accumulate",
    "accumulate_agents",
    "estimate_states",
    "identify",
    "identify_chunks",
    "identify_log",
    "past_states",
    "predict",
    "search",
    "search_agents",
]

_MODULES = {
    "AgentStats": ".agents",
    "accumulate_agents": ".agents",
    "identify_chunks": ".agents",
    "identify_log": ".agents",
    "search_agents": ".agents",
    "accumulate": ".cva",
    "Identification": ".model",
    "Model": ".model",
    "estimate_states": ".model",
    "past_states": ".model",
    "predict": ".model",
    "SearchOptions": ".options",
    "SearchRow": ".options",
    "identify": ".procedure",
    "search": ".procedure",
    "WindowStats": ".windows",
}
__getattr__, __dir__ = lazy_exports(__name__, _MODULES)

"""Jobs over files: identify one log end to end, split one big log, run many logs.

::

    pipeline  identify_path(log) -> LogResult: read, identify every agent, write models
    split     identify_split(log, parts): row ranges accumulated apart, merged, searched once
    batch     run_ordered(func, items): in process, a process pool or Dask, in argument order

The names below are imported on first use.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import lazy_exports

if TYPE_CHECKING:
    from .batch import Outcome, default_jobs, expand_paths, run_ordered
    from .pipeline import AgentResult, LogResult, identify_path, model_path
    from .split import anchor_ranges, identify_split

__all__ = [
    "AgentResult",
    "LogResult",
    "Outcome",
    "anchor_ranges",
    "default_jobs",
    "expand_paths",
    "identify_path",
    "identify_split",
    "model_path",
    "run_ordered",
]

_MODULES = {
    "Outcome": ".batch",
    "default_jobs": ".batch",
    "expand_paths": ".batch",
    "run_ordered": ".batch",
    "AgentResult": ".pipeline",
    "LogResult": ".pipeline",
    "identify_path": ".pipeline",
    "model_path": ".pipeline",
    "anchor_ranges": ".split",
    "identify_split": ".split",
}
__getattr__, __dir__ = lazy_exports(__name__, _MODULES)

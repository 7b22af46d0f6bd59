"""Jobs over files: identify one log end to end, split one big log, run many logs.

::

    pipeline  identify_path(log) -> LogResult: read, identify every agent, write models
    split     identify_split(log, parts): row ranges accumulated apart, merged, searched once
    batch     run_ordered(func, items): in process, a process pool or Dask, in argument order
"""

from __future__ import annotations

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

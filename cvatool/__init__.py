"""cvatool: CVA identification, strategy classification and Q-learning for robot logs.

Implements Uchibe, Asada & Hosoda, *Strategy Classification in Multi-agent
Environment* (CVA with AIC order selection, paper Eqs. 1-7; tabular
Q-learning on the quantized CVA state, Eq. 9).  The pipeline's packages:
:mod:`cvatool.io` (files), :mod:`cvatool.ident` (identification),
:mod:`cvatool.classify`, :mod:`cvatool.rl` (learning), :mod:`cvatool.sim`
(the simulated world), :mod:`cvatool.jobs` (per-log jobs, batches),
:mod:`cvatool.reproduce` (the paper's tables) and :mod:`cvatool.cli`.
Importing a package imports no more than it needs; ``__version__`` is read
from the installed distribution's metadata (``pyproject.toml`` holds it).
"""

from __future__ import annotations

from typing import Any

from .contract import CONTRACT_VERSION, Log
from .errors import CvatoolError, IdentificationError, LogError, ModelError, OptionError

__all__ = [
    "CONTRACT_VERSION",
    "CvatoolError",
    "IdentificationError",
    "Log",
    "LogError",
    "ModelError",
    "OptionError",
    "__version__",
]


def __getattr__(name: str) -> Any:
    """``__version__``, from the package metadata (importlib.metadata is imported on demand)."""
    if name == "__version__":
        from importlib.metadata import version

        value = version("cvatool")
        globals()["__version__"] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

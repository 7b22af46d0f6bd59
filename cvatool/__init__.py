"""cvatool: CVA identification, strategy classification and Q-learning for robot logs.

Implements Uchibe, Asada & Hosoda, *Strategy Classification in Multi-agent
Environment* (CVA with AIC order selection, paper Eqs. 1-7; tabular
Q-learning on the quantized CVA state, Eq. 9).
"""

from __future__ import annotations

from .contract import CONTRACT_VERSION, Log
from .errors import CvatoolError, IdentificationError, LogError, ModelError

__all__ = [
    "CONTRACT_VERSION",
    "CvatoolError",
    "IdentificationError",
    "Log",
    "LogError",
    "ModelError",
]
__version__ = "0.1.0"

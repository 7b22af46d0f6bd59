"""Classification of identified agents in the space (n/p, l) (paper Figure 1).

The pipeline::

    prototypes  the labelled points (the paper's, or a CSV/JSON file)
    space       nearest-prototype rule, predictability, one row per model
    plot        the plane with the class regions, the prototypes and the agents

Examples
--------
>>> from cvatool import classify
>>> classify.classify_point(2.0, 2.0)[0].agent_class
'passive'
"""

from __future__ import annotations

from .prototypes import CLASSES, DEFAULT_PROTOTYPES, Prototype, PrototypeError, load_prototypes
from .space import (
    MOVER_THRESHOLD_DB,
    TIE_TOLERANCE,
    classify_model,
    classify_models,
    classify_point,
    classify_points,
    predictability_db,
)

__all__ = [
    "CLASSES",
    "DEFAULT_PROTOTYPES",
    "MOVER_THRESHOLD_DB",
    "TIE_TOLERANCE",
    "Prototype",
    "PrototypeError",
    "classify_model",
    "classify_models",
    "classify_point",
    "classify_points",
    "load_prototypes",
    "predictability_db",
]

"""Classification of identified agents in the space (n/p, l) (paper Figure 1).

The pipeline::

    prototypes  the labelled points (the paper's, or a CSV/JSON file) and the rule's constants
    space       nearest-prototype rule, predictability, one row per model
    plot        the plane with the class regions, the prototypes and the agents

The names below are imported on first use.

Examples
--------
>>> from cvatool import classify
>>> classify.classify_point(2.0, 2.0)[0].agent_class
'passive'
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import lazy_exports

if TYPE_CHECKING:
    from .prototypes import (
        CLASSES,
        DEFAULT_PROTOTYPES,
        MOVER_THRESHOLD_DB,
        TIE_TOLERANCE,
        Prototype,
        PrototypeError,
        load_prototypes,
    )
    from .space import (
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

_MODULES = {
    name: ".prototypes"
    for name in (
        "CLASSES",
        "DEFAULT_PROTOTYPES",
        "MOVER_THRESHOLD_DB",
        "TIE_TOLERANCE",
        "Prototype",
        "PrototypeError",
        "load_prototypes",
    )
} | {
    name: ".space"
    for name in (
        "classify_model",
        "classify_models",
        "classify_point",
        "classify_points",
        "predictability_db",
    )
}
__getattr__, __dir__ = lazy_exports(__name__, _MODULES)

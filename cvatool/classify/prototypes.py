"""The labelled points of the classification plane: the paper's, or read from a file.

A prototype is a point ``(n/p, l)`` with a class (``stationary`` | ``passive``
| ``active``, docs/contract.md, section 4).  :data:`DEFAULT_PROTOTYPES` are the
paper's
points (Figure 1, Tables 1-3); :func:`load_prototypes` reads others from CSV
or JSON.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import OptionError, PrototypeError

__all__ = [
    "CLASSES",
    "DEFAULT_PROTOTYPES",
    "MOVER_THRESHOLD_DB",
    "TIE_TOLERANCE",
    "Prototype",
    "PrototypeError",
    "load_prototypes",
]

CLASSES: tuple[str, ...] = ("stationary", "passive", "active")
"""The classes (docs/contract.md, section 4), from the simplest to the most complex (tie order)."""

TIE_TOLERANCE = 1e-9
"""Relative tolerance under which two distances to prototypes count as equal."""

MOVER_THRESHOLD_DB = 26.0
"""Default ``predictability`` (dB) at or above which an active agent is a predictable mover.

A calibration on our simulator, not a number from the paper: on the
``sample_data/`` explore logs (default settings, 0.5 px noise) the opponent's
predictability is 23.9 dB for the random walk and 27.3-28.0 dB for
forward-left/right (28.3 dB standing still); 26 dB lies between.  The paper
gives no number ("the prediction error is much smaller than that of random
walk"); recalibrate with ``--mover-threshold`` for other data.
"""


@dataclass(frozen=True)
class Prototype:
    """One labelled point of the classification plane.

    Attributes
    ----------
    name : str
        What the point stands for (``"ball"``), shown in plots and rows.
    agent_class : str
        One of :data:`CLASSES`.
    n_over_p : float
        x coordinate, the state dimension per output feature.
    l : float
        y coordinate, the lag.
    """

    name: str
    agent_class: str
    n_over_p: float
    l: float

    def __post_init__(self) -> None:
        if self.agent_class not in CLASSES:
            raise OptionError(
                "agent_class",
                self.agent_class,
                CLASSES,
                f"prototype {self.name!r}: class {self.agent_class!r} is not one "
                "of " + ", ".join(CLASSES),
            )
        if not (math.isfinite(self.n_over_p) and math.isfinite(self.l)):
            raise OptionError(
                "prototype",
                (self.n_over_p, self.l),
                "finite coordinates",
                f"prototype {self.name!r}: coordinates must be finite numbers",
            )


DEFAULT_PROTOTYPES: tuple[Prototype, ...] = (
    Prototype("goal and line", "stationary", 0.5, 1.0),
    Prototype("stationary opponent", "stationary", 0.75, 1.0),
    Prototype("ball", "passive", 2.0, 2.0),
    Prototype("moving opponent", "active", 1.5, 3.0),
)
"""The paper's points (Figure 1, Tables 1-3; docs/notes.md, note 14)."""


# --- prototype files -------------------------------------------------------------------------


def _prototype_from_record(rec: Mapping[str, Any], where: str, path: Path) -> Prototype:
    missing = [k for k in ("class", "n_over_p", "l") if k not in rec or rec[k] in (None, "")]
    if missing:
        raise PrototypeError(path, f"{where}: missing " + ", ".join(missing))
    try:
        x, y = float(rec["n_over_p"]), float(rec["l"])
    except (TypeError, ValueError):
        raise PrototypeError(path, f"{where}: n_over_p and l must be numbers") from None
    name = str(rec.get("name") or rec["class"])
    try:
        return Prototype(name, str(rec["class"]).strip(), x, y)
    except OptionError as err:
        raise PrototypeError(path, f"{where}: {err.problem}") from None


def load_prototypes(path: str | Path) -> tuple[Prototype, ...]:
    """Read prototypes from a CSV or JSON file (chosen by extension).

    CSV (``.csv``): a header row with the columns ``class``, ``n_over_p``,
    ``l`` and optionally ``name``; one prototype per row::

        name,class,n_over_p,l
        goal,stationary,0.33,1
        ball,passive,2,2

    JSON (``.json``): a list of objects with the same keys, or an object
    ``{"prototypes": [...]}``.  ``class`` must be one of :data:`CLASSES`
    (docs/contract.md, section 4); ``name`` defaults to the class.  Order matters only
    for
    ties within one class.

    Raises
    ------
    PrototypeError
        Missing or unreadable file, unknown extension, no prototypes, a
        missing field, a non-numeric coordinate or an unknown class.
    """
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in (".csv", ".json"):
        raise PrototypeError(p, "prototype file must be .csv or .json")
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise PrototypeError(p, "no such file") from None
    except (OSError, UnicodeDecodeError) as err:
        raise PrototypeError(p, f"cannot read: {err}") from None
    records: list[Any]
    if suffix == ".json":
        try:
            doc = json.loads(text)
        except json.JSONDecodeError as err:
            raise PrototypeError(p, f"not JSON: {err.msg} at line {err.lineno}") from None
        if isinstance(doc, Mapping) and "prototypes" in doc:
            doc = doc["prototypes"]
        if not isinstance(doc, list):
            raise PrototypeError(p, "expected a list of prototypes")
        records = doc
    else:
        reader = csv.DictReader(text.splitlines())
        fields = [f.strip() for f in (reader.fieldnames or [])]
        missing = [k for k in ("class", "n_over_p", "l") if k not in fields]
        if missing:
            raise PrototypeError(p, "CSV header lacks " + ", ".join(missing))
        records = [{(k or "").strip(): v for k, v in row.items()} for row in reader]
    protos = []
    for i, rec in enumerate(records, start=1):
        where = f"prototype {i}"
        if not isinstance(rec, Mapping):
            raise PrototypeError(p, f"{where}: not an object")
        protos.append(_prototype_from_record(rec, where, p))
    if not protos:
        raise PrototypeError(p, "no prototypes")
    return tuple(protos)

"""JSON: the one sanitiser, and the package's JSON Schemas of the contract's documents.

:func:`json_safe` turns numpy values into plain JSON types and non-finite
floats into null; :func:`load_schema` reads a schema shipped as package data.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Mapping
from importlib import resources
from typing import Any

SCHEMAS = ("classification", "log_cmd", "log_obs", "log_reward", "log_truth", "model", "qtable")
"""The JSON Schemas shipped in ``cvatool/schemas/`` (package data)."""


def json_safe(value: Any, *, strict: bool = False) -> Any:
    """``value`` with only plain JSON types: lists, dicts, str, int, float, bool, None.

    numpy arrays and scalars become lists and numbers, tuples lists, dataclasses
    dicts, mapping keys strings.  A non-finite float (JSON has none) becomes
    ``None``, or with ``strict`` raises ``ValueError``.

    Examples
    --------
    >>> import numpy as np
    >>> json_safe({"a": np.arange(2), "b": (np.float64(0.5), float("nan"))})
    {'a': [0, 1], 'b': [0.5, None]}
    """
    if isinstance(value, str | bool) or value is None:
        return value
    if isinstance(value, int):
        return int(value)
    if isinstance(value, float):
        if math.isfinite(value):
            return float(value)
        if strict:
            raise ValueError(f"{value!r} has no JSON form")
        return None
    if isinstance(value, Mapping):
        return {str(k): json_safe(v, strict=strict) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v, strict=strict) for v in value]
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return json_safe(dataclasses.asdict(value), strict=strict)
    tolist = getattr(value, "tolist", None)
    if callable(tolist):  # numpy arrays and scalars
        return json_safe(tolist(), strict=strict)
    raise TypeError(f"{type(value).__name__} is not JSON serializable")


def load_schema(name: str) -> dict[str, Any]:
    """The JSON Schema ``<name>.schema.json`` shipped with the package (see :data:`SCHEMAS`).

    Read with :mod:`importlib.resources`, so it works from a wheel or a zip too.

    Examples
    --------
    >>> load_schema("model")["title"][:7]
    'cvatool'
    """
    if name not in SCHEMAS:
        from ..errors import OptionError

        raise OptionError("schema", name, SCHEMAS)
    text = (
        resources.files("cvatool")
        .joinpath("schemas", f"{name}.schema.json")
        .read_text(encoding="utf-8")
    )
    doc: dict[str, Any] = json.loads(text)
    return doc

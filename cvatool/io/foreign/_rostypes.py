"""ROS message types as rosbags' type store describes them: field paths, numeric leaves.

A type is ``typestore.fielddefs[name] = (constants, fields)``; a field is
``(name, (nodetype, detail))`` with nodetype BASE (``(primitive, bound)``),
NAME (a message type), ARRAY (``(element, length)``) or SEQUENCE
(``(element, bound)``).  This module walks that tree to check the field
path a mapping names and to list what ``inspect --fields`` shows.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from rosbags.interfaces import Nodetype

HEADER_TYPES = frozenset({"std_msgs/msg/Header"})
TIME_TYPES = frozenset({"builtin_interfaces/msg/Time"})

NUMERIC = {
    "bool": "bool",
    "byte": "uint8",
    "char": "uint8",
    "int8": "int8",
    "uint8": "uint8",
    "int16": "int16",
    "uint16": "uint16",
    "int32": "int32",
    "uint32": "uint32",
    "int64": "int64",
    "uint64": "uint64",
    "float32": "float32",
    "float64": "float64",
}
"""ROS primitive -> numpy dtype name, for the primitives a column can hold."""

SIZE = {
    "bool": 1, "byte": 1, "char": 1, "int8": 1, "uint8": 1, "int16": 2, "uint16": 2,
    "int32": 4, "uint32": 4, "int64": 8, "uint64": 8, "float32": 4, "float64": 8,
}  # fmt: skip

MAX_LISTED_ARRAY = 16
"""Fixed arrays up to this length are listed element by element by ``--fields``."""

Desc = tuple[Any, Any]
Path = tuple[str | int, ...]


class _FieldPathError(ValueError):
    """A field path does not name a numeric leaf of the type (the message says why)."""


def fields_of(typestore: Any, msgtype: str) -> list[tuple[str, Desc]]:
    """The fields of a message type, in wire order."""
    return list(typestore.fielddefs[msgtype][1])


def has_header(typestore: Any, msgtype: str) -> bool:
    """Whether the type's first field is ``header`` of type ``std_msgs/msg/Header``."""
    fields = fields_of(typestore, msgtype)
    if not fields:
        return False
    name, (kind, detail) = fields[0]
    return name == "header" and kind == Nodetype.NAME and detail in HEADER_TYPES


def header_stamp_paths(typestore: Any) -> tuple[Path, Path]:
    """The paths of ``header.stamp.sec`` and ``header.stamp.nanosec``."""
    return ("header", "stamp", "sec"), ("header", "stamp", "nanosec")


@dataclass(frozen=True)
class Leaf:
    """A numeric leaf that a path names."""

    primitive: str
    in_sequence: bool  # an element of a variable-length sequence (may be absent)


def resolve(typestore: Any, msgtype: str, path: Path) -> Leaf:
    """Check that ``path`` names a numeric leaf of ``msgtype``.

    Raises
    ------
    _FieldPathError
        With the reason (unknown field, not numeric, missing or out-of-range index).
    """
    kind: Any = Nodetype.NAME
    detail: Any = msgtype
    in_seq = False
    done: list[str | int] = []
    steps = list(path)
    while True:
        where = _text(done) or "the message"
        if kind == Nodetype.NAME:
            if not steps:
                raise _FieldPathError(f"{where} is a message ({detail}), not a number")
            step = steps.pop(0)
            if isinstance(step, int):
                raise _FieldPathError(f"{where} is not an array")
            found = dict(fields_of(typestore, detail)).get(step)
            if found is None:
                raise _FieldPathError(f"{detail} has no field {step!r}")
            done.append(step)
            kind, detail = found
        elif kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            if not steps or not isinstance(steps[0], int):
                raise _FieldPathError(f"{where} is an array: give an index, e.g. {where}[0]")
            index = steps.pop(0)
            (sub_kind, sub_detail), length = detail
            if kind == Nodetype.ARRAY and index >= length:
                raise _FieldPathError(f"{where} has {length} elements, no [{index}]")
            in_seq = in_seq or kind == Nodetype.SEQUENCE
            done.append(index)
            kind, detail = sub_kind, sub_detail
        else:
            primitive = detail[0]
            if steps:
                raise _FieldPathError(f"{where} is a {primitive}, it has no {_text(steps)!r}")
            if primitive not in NUMERIC:
                raise _FieldPathError(f"{where} is a {primitive}, not a number")
            return Leaf(primitive, in_seq)


def _text(steps: list[str | int]) -> str:
    out = ""
    for s in steps:
        out += f"[{s}]" if isinstance(s, int) else (f".{s}" if out else s)
    return out


def numeric_fields(typestore: Any, msgtype: str) -> list[tuple[str, str]]:
    """Every numeric field path of a type, with its primitive, as ``--map`` names them.

    Fixed arrays of up to :data:`MAX_LISTED_ARRAY` elements are listed element by
    element; longer ones as ``name[0..N-1]``; sequences as ``name[i]``.
    """
    return list(_walk(typestore, msgtype, "", 0))


def _walk(typestore: Any, msgtype: str, prefix: str, depth: int) -> Iterator[tuple[str, str]]:
    if depth > 12:  # a recursive type cannot be on the wire, but do not loop on one
        return
    for name, desc in fields_of(typestore, msgtype):
        yield from _walk_desc(typestore, desc, f"{prefix}{name}", depth)


def _walk_desc(typestore: Any, desc: Desc, path: str, depth: int) -> Iterator[tuple[str, str]]:
    kind, detail = desc
    if kind == Nodetype.BASE:
        if detail[0] in NUMERIC:
            yield path, detail[0]
    elif kind == Nodetype.NAME:
        yield from _walk(typestore, detail, path + ".", depth + 1)
    else:
        sub, length = detail
        if kind == Nodetype.ARRAY and length <= MAX_LISTED_ARRAY:
            for i in range(length):
                yield from _walk_desc(typestore, sub, f"{path}[{i}]", depth + 1)
        elif kind == Nodetype.ARRAY:
            yield from _walk_desc(typestore, sub, f"{path}[0..{length - 1}]", depth + 1)
        else:
            yield from _walk_desc(typestore, sub, f"{path}[i]", depth + 1)

"""Per-topic decoders: from a batch of raw messages to numpy columns of the mapped fields.

:class:`RosDecoder` handles CDR (ROS 2) and ROS 1 messages with the
vectorised plans of :mod:`._cdr` (rosbags' deserializer where a plan cannot
go); :class:`JsonDecoder` handles JSON messages (one ``json.loads`` per
batch).  Both give the header stamp in ns when ``stamp=True`` and the type
has one (ROS ``header.stamp``; JSON ``header.stamp`` or Foxglove's
``timestamp``, as ``{sec, nanosec|nsec}``).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..mapping import format_field
from ._cdr import Plan, _MessageDecodeError, _Unplannable, deserialize_fields
from ._rostypes import Path, _FieldPathError, has_header, numeric_fields, resolve

NS = 1_000_000_000
SEC = ("header", "stamp", "sec")
NSEC = ("header", "stamp", "nanosec")


class TopicDecoder:
    """What the aligner needs of a topic's messages."""

    msgtype: str

    @property
    def has_header(self) -> bool:
        """Whether messages carry a header stamp."""
        raise NotImplementedError

    def fields(self) -> list[tuple[str, str]]:
        """Numeric field paths (as ``--map`` names them) with their types."""
        raise NotImplementedError

    def check(self, path: Path) -> str | None:
        """Why ``path`` is not a numeric field of this topic, or None if it is (or may be)."""
        raise NotImplementedError

    def decode(
        self, raws: Sequence[bytes], paths: Sequence[Path], stamp: bool
    ) -> tuple[np.ndarray | None, dict[Path, np.ndarray]]:
        """Header stamps (int64 ns, or None) and float64 values of ``paths``, one per message.

        Raises
        ------
        _MessageDecodeError
            A message that cannot be decoded (its index in the batch).
        _FieldPathError
            A path that the messages show to be absent or not numeric.
        """
        raise NotImplementedError


class RosDecoder(TopicDecoder):
    """CDR or ROS 1 messages of one type from a rosbags type store."""

    def __init__(self, typestore: Any, msgtype: str, ros1: bool, display: str) -> None:
        self.typestore = typestore
        self.type_name = msgtype
        self.msgtype = display
        self.ros1 = ros1
        self._header = has_header(typestore, msgtype)
        self._plans: dict[tuple[Path, ...], Plan | None] = {}

    @property
    def has_header(self) -> bool:
        return self._header

    def fields(self) -> list[tuple[str, str]]:
        return numeric_fields(self.typestore, self.type_name)

    def check(self, path: Path) -> str | None:
        try:
            resolve(self.typestore, self.type_name, path)
        except _FieldPathError as err:
            return str(err)
        return None

    def decode(
        self, raws: Sequence[bytes], paths: Sequence[Path], stamp: bool
    ) -> tuple[np.ndarray | None, dict[Path, np.ndarray]]:
        use_stamp = stamp and self._header
        want = tuple(dict.fromkeys([*paths, *((SEC, NSEC) if use_stamp else ())]))
        if not raws:
            empty = {p: np.empty(0) for p in paths}
            return (np.empty(0, np.int64) if use_stamp else None), empty
        if want not in self._plans:
            try:
                self._plans[want] = Plan(self.typestore, self.type_name, want, self.ros1)
            except _Unplannable:
                self._plans[want] = None
        plan = self._plans[want]
        got: dict[Path, np.ndarray] | None = None
        if plan is not None:
            try:
                got = plan.run(raws)
            except _MessageDecodeError:
                got = None  # big-endian CDR, or a bad message: rosbags decides and says why
        if got is None:
            exact = frozenset((SEC, NSEC))
            got = deserialize_fields(self.typestore, self.type_name, raws, want, self.ros1, exact)
        stamps = None
        if use_stamp:
            stamps = got[SEC].astype(np.int64) * NS + got[NSEC].astype(np.int64)
        return stamps, {p: got[p].astype(np.float64, copy=False) for p in paths}


_NUMBER_TYPES = ("number", "integer", "boolean")


class JsonDecoder(TopicDecoder):
    """JSON messages, described by a JSON Schema when the file has one."""

    def __init__(self, schema: dict[str, Any] | None, name: str) -> None:
        self.schema = schema if isinstance(schema, dict) and schema.get("properties") else None
        self.msgtype = name or "(json)"
        self._header: bool | None = None
        self._seen: dict[str, str] = {}  # fields seen in messages, when there is no schema
        if self.schema is not None:
            props = self.schema["properties"]
            self._header = _stamp_key(props) is not None

    @property
    def has_header(self) -> bool:
        return bool(self._header)

    def fields(self) -> list[tuple[str, str]]:
        if self.schema is not None:
            return list(_schema_fields(self.schema, ""))
        return sorted(self._seen.items())

    def learn(self, docs: Sequence[Any]) -> None:
        """Note the numeric fields of sample messages (for a topic without a schema)."""
        for doc in docs:
            for path, kind in _doc_fields(doc, ""):
                self._seen.setdefault(path, kind)
        if self._header is None and docs and isinstance(docs[0], dict):
            self._header = _stamp_key(docs[0]) is not None

    def check(self, path: Path) -> str | None:
        if self.schema is None:
            if not self._seen:
                return None  # decided on the first messages
            text = format_field(path)
            generic = _generic(path)
            if text in self._seen or generic in self._seen:
                return None
            return f"no numeric field {text!r} in the messages"
        node: Any = self.schema
        for step in path:
            if not isinstance(node, dict):
                return f"no field {format_field(path)!r}"
            if isinstance(step, int):
                if "array" not in _types(node):
                    return f"{format_field(path)!r}: not an array where [{step}] is"
                node = node.get("items", {})
            else:
                node = (node.get("properties") or {}).get(step)
                if node is None:
                    return f"the schema has no field {format_field(path)!r}"
        if not isinstance(node, dict) or not set(_types(node)) & set(_NUMBER_TYPES):
            return f"{format_field(path)!r} is not a number"
        return None

    def decode(
        self, raws: Sequence[bytes], paths: Sequence[Path], stamp: bool
    ) -> tuple[np.ndarray | None, dict[Path, np.ndarray]]:
        try:
            docs = json.loads(b"[" + b",".join(raws) + b"]")
        except ValueError:
            for i, raw in enumerate(raws):  # find the culprit
                try:
                    json.loads(raw)
                except ValueError as err:
                    raise _MessageDecodeError(i, f"not valid JSON ({err})") from err
            raise
        for i, doc in enumerate(docs):
            if not isinstance(doc, dict):
                raise _MessageDecodeError(i, "not a JSON object")
        if self.schema is None and not self._seen:
            self.learn(docs[:100])
            for p in paths:
                why = self.check(p)
                if why is not None:
                    raise _FieldPathError(why)
        if self._header is None:
            self._header = bool(docs) and _stamp_key(docs[0]) is not None
        out = {p: self._column(docs, p) for p in paths}
        stamps = None
        if stamp and self._header:
            stamps = np.array([_stamp(d) for d in docs], dtype=np.int64)
        return stamps, out

    def _column(self, docs: Sequence[dict[str, Any]], path: Path) -> np.ndarray:
        out = np.empty(len(docs))
        for i, doc in enumerate(docs):
            v: Any = doc
            for step in path:
                if isinstance(step, int):
                    v = v[step] if isinstance(v, list) and step < len(v) else None
                else:
                    v = v.get(step) if isinstance(v, dict) else None
                if v is None:
                    break
            if v is None:
                out[i] = np.nan
            elif type(v) in (int, float, bool):
                out[i] = v
            else:
                raise _FieldPathError(f"{format_field(path)!r} is not a number (message {i})")
        return out


def _types(node: dict[str, Any]) -> list[str]:
    t = node.get("type", [])
    return [t] if isinstance(t, str) else list(t)


def _schema_fields(node: dict[str, Any], prefix: str) -> list[tuple[str, str]]:
    out: list[tuple[str, str]] = []
    kinds = _types(node)
    if "object" in kinds or "properties" in node:
        for name, sub in (node.get("properties") or {}).items():
            if isinstance(sub, dict):
                out += _schema_fields(sub, f"{prefix}.{name}" if prefix else name)
    elif "array" in kinds and isinstance(node.get("items"), dict):
        out += _schema_fields(node["items"], f"{prefix}[i]")
    else:
        numeric = [k for k in kinds if k in _NUMBER_TYPES]
        if numeric and prefix:
            out.append((prefix, numeric[0]))
    return out


def _doc_fields(doc: Any, prefix: str) -> list[tuple[str, str]]:
    if isinstance(doc, dict):
        return [
            f
            for name, sub in doc.items()
            for f in _doc_fields(sub, f"{prefix}.{name}" if prefix else name)
        ]
    if isinstance(doc, list):
        return _doc_fields(doc[0], f"{prefix}[i]") if doc else []
    if isinstance(doc, bool):
        return [(prefix, "boolean")]
    if isinstance(doc, int | float):
        return [(prefix, "number")]
    return []


def _generic(path: Path) -> str:
    """The path with every index as ``[i]``, as fields seen in messages are listed."""
    return "".join(
        "[i]" if isinstance(s, int) else (f".{s}" if i else s) for i, s in enumerate(path)
    )


def _stamp_key(props: dict[str, Any]) -> str | None:
    header = props.get("header")
    if isinstance(header, dict):
        inner = header.get("properties", header)
        if isinstance(inner, dict) and "stamp" in inner:
            return "header"
    if "timestamp" in props:
        return "timestamp"
    return None


def _stamp(doc: dict[str, Any]) -> int:
    t = doc.get("header", {}).get("stamp") if isinstance(doc.get("header"), dict) else None
    if t is None:
        t = doc.get("timestamp")
    if not isinstance(t, dict):
        raise _FieldPathError("a message has no header.stamp or timestamp {sec, nsec}")
    nsec = t.get("nanosec", t.get("nsec", 0))
    sec = t.get("sec", 0)
    if type(sec) is not int or type(nsec) is not int:
        raise _FieldPathError("a message's stamp is not {sec, nsec} integers")
    return sec * NS + nsec

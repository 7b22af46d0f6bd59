"""Vectorised extraction of numeric fields from serialized ROS messages (CDR and ROS 1).

Decoding every message into Python objects costs microseconds per message;
a mapping needs a few numbers from each.  So the wire layout of the type is
walked once into a plan (skip, align, read, string, sequence), and the plan
is run over a whole batch of messages at once with numpy: the byte position
is one integer while every message agrees on it, and an array of positions
after the first variable-length field (a string, a sequence).

Wire rules (ROS 2 CDR, XCDR1 little endian, as ``rosbags.serde.cdr``): a
4-byte encapsulation header, then fields in order, each primitive aligned
to its size (relative to the end of the header); a string is a uint32 length
(with the terminating NUL) then its bytes; a sequence a uint32 count, then
(only when it is not empty) padding to its element's alignment and the
elements.  ROS 1: no header, no alignment, strings without the NUL.

A type the plan cannot walk (a sequence of messages or strings before a
mapped field) and big-endian CDR fall back to rosbags' own deserializer,
message by message, which gives the same numbers more slowly.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from rosbags.interfaces import Nodetype

from ._rostypes import NUMERIC, SIZE, Path, fields_of

MAX_UNROLL = 4096
"""Fixed arrays of strings or messages longer than this are not planned (fallback)."""


class _Unplannable(Exception):
    """The layout up to the last mapped field varies in a way the plan does not follow."""


class _MessageDecodeError(ValueError):
    """A message is shorter than its type, or not CDR; ``index`` is its place in the batch."""

    def __init__(self, index: int, problem: str) -> None:
        super().__init__(problem)
        self.index = index
        self.problem = problem


@dataclass
class _Read:
    path: Path
    primitive: str


@dataclass
class _Seq:
    size: int
    align: int
    reads: list[tuple[Path, int, str]] = field(default_factory=list)  # (path, index, primitive)


Op = tuple[str, Any]


class Plan:
    """The walk of one message type for a set of numeric leaf paths.

    Parameters
    ----------
    typestore
        rosbags type store holding ``msgtype`` and the types it uses.
    msgtype : str
        The message type.
    paths : sequence of tuple
        Leaf paths (checked beforehand with :func:`~._rostypes.resolve`).
    ros1 : bool
        ROS 1 wire format instead of CDR.

    Raises
    ------
    _Unplannable
        The type needs the per-message fallback for these paths.
    """

    def __init__(self, typestore: Any, msgtype: str, paths: Sequence[Path], ros1: bool) -> None:
        self.ros1 = ros1
        self.paths = list(dict.fromkeys(paths))
        self._wanted = set(self.paths)
        self._prefixes = {p[:i] for p in self.paths for i in range(len(p) + 1)}
        self._ops: list[Op] = []
        self._found: set[Path] = set()
        self._ts = typestore
        self._struct(msgtype, ())
        if self._found != self._wanted:
            raise _Unplannable(f"not planned: {sorted(map(str, self._wanted - self._found))}")
        last = max(i for i, op in enumerate(self._ops) if op[0] in ("read", "seq"))
        self.ops = self._ops[: last + 1]

    # -- planning ------------------------------------------------------------------------

    def _align(self, a: int) -> None:
        if not self.ros1 and a > 1:
            self._ops.append(("align", a))

    def _skip(self, n: int) -> None:
        if n:
            if self._ops and self._ops[-1][0] == "skip":
                self._ops[-1] = ("skip", self._ops[-1][1] + n)
            else:
                self._ops.append(("skip", n))

    def _done(self) -> bool:
        return self._found == self._wanted

    def _struct(self, msgtype: str, prefix: Path) -> None:
        for name, desc in fields_of(self._ts, msgtype):
            if self._done():
                return
            self._desc(desc, (*prefix, name))

    def _desc(self, desc: tuple[Any, Any], path: Path) -> None:
        kind, detail = desc
        if kind == Nodetype.BASE:
            self._base(detail[0], path)
        elif kind == Nodetype.NAME:
            self._struct(detail, path)
        elif kind == Nodetype.ARRAY:
            (sub_kind, sub_detail), length = detail
            if sub_kind == Nodetype.BASE and sub_detail[0] in SIZE:
                size = SIZE[sub_detail[0]]
                self._align(size)
                for i in range(length):
                    if (*path, i) in self._wanted:
                        self._ops.append(("read", _Read((*path, i), sub_detail[0])))
                        self._found.add((*path, i))
                    self._skip(size)
            else:
                if length > MAX_UNROLL:
                    raise _Unplannable(f"{path}: array of {length} strings or messages")
                for i in range(length):
                    if self._done():
                        return
                    self._desc((sub_kind, sub_detail), (*path, i))
        else:
            (sub_kind, sub_detail), _bound = detail
            if sub_kind == Nodetype.BASE and sub_detail[0] in SIZE:
                size = SIZE[sub_detail[0]]
                seq = _Seq(size, size if not self.ros1 else 1)
                for p in self._wanted:
                    if len(p) == len(path) + 1 and p[: len(path)] == path:
                        index = p[-1]
                        assert isinstance(index, int)
                        seq.reads.append((p, index, sub_detail[0]))
                        self._found.add(p)
                self._align(4)
                self._ops.append(("seq", seq))
            else:  # the fields still wanted lie in or after it: offsets vary per element
                raise _Unplannable(f"{path}: sequence of strings or messages")

    def _base(self, primitive: str, path: Path) -> None:
        if primitive in ("string", "wstring"):
            if primitive == "wstring":
                raise _Unplannable(f"{path}: wstring")
            self._align(4)
            self._ops.append(("string", None))
            return
        size = SIZE[primitive]
        self._align(size)
        if path in self._wanted:
            self._ops.append(("read", _Read(path, primitive)))
            self._found.add(path)
        self._skip(size)

    # -- running -------------------------------------------------------------------------

    def run(self, raws: Sequence[bytes]) -> dict[Path, np.ndarray]:
        """Extract the planned fields from every message of a batch.

        Returns
        -------
        dict
            Path -> array of the leaf's dtype, or float64 with NaN where a
            sequence element is absent.

        Raises
        ------
        _MessageDecodeError
            A message too short for its type, or (CDR) without a
            little-endian encapsulation header: the caller falls back or
            reports it.
        """
        n = len(raws)
        lengths = np.fromiter(map(len, raws), dtype=np.int64, count=n)
        ends = np.cumsum(lengths)
        starts = ends - lengths
        buf = np.frombuffer(b"".join(raws), dtype=np.uint8)
        base = 0
        if not self.ros1:
            short = np.flatnonzero(lengths < 4)
            if len(short):
                raise _MessageDecodeError(int(short[0]), "message shorter than a CDR header")
            bad = np.flatnonzero((buf[starts] != 0) | (buf[starts + 1] != 1))
            if len(bad):
                raise _MessageDecodeError(int(bad[0]), "not little-endian CDR")
            base = 4
        origin = starts + base
        pos: int | np.ndarray = 0
        out: dict[Path, np.ndarray] = {}

        def gather(at: int | np.ndarray, primitive: str) -> np.ndarray:
            size = SIZE[primitive]
            where = origin + at
            over = np.flatnonzero(where + size > ends)
            if len(over):
                raise _MessageDecodeError(int(over[0]), "message shorter than its type")
            idx = where[:, None] + np.arange(size)
            dtype = np.dtype(NUMERIC[primitive]).newbyteorder("<")
            return buf[idx].reshape(n * size).view(dtype)

        for kind, arg in self.ops:
            if kind == "skip":
                pos = pos + arg
            elif kind == "align":
                pos = (pos + (arg - 1)) & -arg
            elif kind == "read":
                out[arg.path] = gather(pos, arg.primitive)
            elif kind == "string":
                length = gather(pos, "uint32").astype(np.int64)
                pos = pos + 4 + length
            else:
                seq: _Seq = arg
                count = gather(pos, "uint32").astype(np.int64)
                pos = pos + 4
                if seq.align > 1:
                    pos = np.where(count > 0, (pos + (seq.align - 1)) & -seq.align, pos)
                for path, index, primitive in seq.reads:
                    present = count > index
                    values = np.full(n, np.nan)
                    rows = np.flatnonzero(present)
                    if len(rows):
                        at = (np.broadcast_to(pos, (n,)) + index * seq.size)[rows]
                        where = origin[rows] + at
                        over = np.flatnonzero(where + seq.size > ends[rows])
                        if len(over):
                            raise _MessageDecodeError(
                                int(rows[over[0]]), "message shorter than its type"
                            )
                        idx = where[:, None] + np.arange(seq.size)
                        dtype = np.dtype(NUMERIC[primitive]).newbyteorder("<")
                        got = buf[idx].reshape(len(rows) * seq.size).view(dtype)
                        values[rows] = got.astype(np.float64)
                    out[path] = values
                pos = pos + count * seq.size
        return out


def deserialize_fields(
    typestore: Any,
    msgtype: str,
    raws: Sequence[bytes],
    paths: Sequence[Path],
    ros1: bool,
    exact: frozenset[Path] = frozenset(),
) -> dict[Path, np.ndarray]:
    """The fallback: rosbags' deserializer per message, then each path walked on the object.

    An index past a sequence's end gives NaN.  Paths in ``exact`` (integer
    leaves such as the stamp's ``sec``) come back as int64, the others as
    float64.  Raises :class:`_MessageDecodeError` for a message rosbags cannot
    decode.
    """
    decode = typestore.deserialize_ros1 if ros1 else typestore.deserialize_cdr
    values: dict[Path, list[Any]] = {p: [] for p in paths}
    for i, raw in enumerate(raws):
        try:
            msg = decode(raw, msgtype)
        except Exception as err:  # rosbags' SerdeError and friends: a corrupt message
            raise _MessageDecodeError(i, str(err) or type(err).__name__) from err
        for p in paths:
            values[p].append(_walk(msg, p))
    return {
        p: np.asarray(v, dtype=np.int64 if p in exact else np.float64) for p, v in values.items()
    }


def _walk(obj: Any, path: Path) -> Any:
    for step in path:
        if isinstance(step, int):
            if step >= len(obj):
                return float("nan")
            obj = obj[step]
        else:
            obj = getattr(obj, step)
    return obj

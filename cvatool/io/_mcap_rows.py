"""From decoded messages to the rows of the log table (docs/contract.md, section 2 to section 1).

A row is a run of messages sharing ``log_time`` and ``episode`` in which no
topic repeats (a repeat starts a new row, which the timestamp check then
refuses).  Messages are taken in file order (cvatool's own files, whose
order is the table's) or in log-time order, ties broken by episode, then by
file order.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pyarrow as pa

from ..contract import FLAG_COLUMNS
from ..errors import LogError
from ._validate import int64_array


@dataclass
class Decoded:
    """Decoded messages in file order: log time, episode, contract channel, and per channel fields.

    ``values[c][field]`` holds the field over channel ``c``'s messages, in order.
    """

    t: np.ndarray
    e: np.ndarray
    ch: np.ndarray
    values: list[dict[str, np.ndarray]]
    partial: np.ndarray
    """Whether a message came from a cut chunk."""

    def __len__(self) -> int:
        return len(self.t)

    def take(self, mask: np.ndarray) -> Decoded:
        """The messages where ``mask`` is true (order kept)."""
        values = []
        for c, fields in enumerate(self.values):
            local = mask[self.ch == c]
            values.append({k: v[local] for k, v in fields.items()})
        return Decoded(self.t[mask], self.e[mask], self.ch[mask], values, self.partial[mask])

    def split_at(self, k: int) -> tuple[Decoded, Decoded]:
        """The first ``k`` messages and the rest (views, no copies)."""
        head, rest = [], []
        for c, fields in enumerate(self.values):
            m = int(np.count_nonzero(self.ch[:k] == c)) if fields else 0
            head.append({f: v[:m] for f, v in fields.items()})
            rest.append({f: v[m:] for f, v in fields.items()})
        parts = [(a[:k], a[k:]) for a in (self.t, self.e, self.ch, self.partial)]
        first = Decoded(parts[0][0], parts[1][0], parts[2][0], head, parts[3][0])
        return first, Decoded(parts[0][1], parts[1][1], parts[2][1], rest, parts[3][1])

    @staticmethod
    def empty(channels: int) -> Decoded:
        """No messages."""
        z = np.zeros(0, dtype=np.int64)
        return Decoded(z.astype(np.uint64), z, z, [{} for _ in range(channels)], z > 0)


def concat(parts: list[Decoded], channels: int) -> Decoded:
    """Messages of several batches, one after the other (a field absent in one is unobserved)."""
    if len(parts) == 1 and len(parts[0].values) == channels:
        return parts[0]
    values: list[dict[str, np.ndarray]] = []
    for c in range(channels):
        names: dict[str, np.dtype[Any]] = {}
        for p in parts:
            if c < len(p.values):
                for k, v in p.values[c].items():
                    names.setdefault(k, v.dtype)
        out = {}
        for k, dtype in names.items():
            chunks = []
            for p in parts:
                got = p.values[c].get(k) if c < len(p.values) else None
                if got is None:
                    m = int(np.count_nonzero(p.ch == c))
                    got = np.zeros(m, dtype=bool) if dtype.kind == "b" else np.full(m, np.nan)
                chunks.append(got)
            out[k] = np.concatenate(chunks)
        values.append(out)
    return Decoded(
        np.concatenate([p.t for p in parts]),
        np.concatenate([p.e for p in parts]),
        np.concatenate([p.ch for p in parts]),
        values,
        np.concatenate([p.partial for p in parts]),
    )


def tail_start(d: Decoded) -> int:
    """Where the trailing run of messages sharing the last message's log time begins."""
    if not len(d):
        return 0
    differs = np.flatnonzero(d.t != d.t[-1])
    return int(differs[-1]) + 1 if len(differs) else 0


def tail(d: Decoded, partial_only: bool = False) -> np.ndarray:
    """The trailing run of messages (file order) sharing the last message's log time.

    With ``partial_only``, only its messages from a cut chunk.
    """
    n = len(d)
    out = np.zeros(n, dtype=bool)
    if not n or (partial_only and not d.partial[-1]):
        return out
    differs = np.flatnonzero(d.t != d.t[-1])
    out[int(differs[-1]) + 1 if len(differs) else 0 :] = True
    if partial_only:
        out &= d.partial
    return out


def _repeats(run: np.ndarray, ch: np.ndarray) -> bool:
    """Whether some channel occurs twice within one run (runs are contiguous)."""
    if len(run) < 2:
        return False
    same = run[1:] == run[:-1]
    if not (same & (ch[1:] <= ch[:-1])).any():  # channels increase within every run
        return False
    order = np.lexsort((ch, run))
    r, c = run[order], ch[order]
    return bool(((r[1:] == r[:-1]) & (c[1:] == c[:-1])).any())


def rows(d: Decoded, prefixes: Sequence[str], by_time: bool) -> dict[str, np.ndarray]:
    """Assemble messages into rows: ``{"": log_time, "episode": ..., column: values}``.

    ``prefixes[c]`` is the column prefix of contract channel ``c`` (``u.``,
    ``y.<agent>.``, ``truth.<object>.``, or ``""`` for ``/reward``).  Fields a
    row lacks are NaN (flags False).  ``by_time``: rows in log-time order
    within each episode, episodes one block each, in episode order (two
    episodes recorded side by side on one clock become two blocks of rows, as
    the contract wants them).
    """
    n = len(d)
    order = np.lexsort((np.arange(n), d.t, d.e)) if by_time else np.arange(n)
    t, e, ch = d.t[order], d.e[order], d.ch[order]
    new = np.ones(n, dtype=bool)
    new[1:] = (t[1:] != t[:-1]) | (e[1:] != e[:-1])
    if _repeats(np.cumsum(new), ch):  # a topic repeats within a run: it starts a new row
        seen: set[int] = set()
        for i in range(n):
            if new[i]:
                seen = set()
            elif int(ch[i]) in seen:
                new[i] = True
                seen = set()
            seen.add(int(ch[i]))
    row_sorted = np.cumsum(new) - 1
    count = int(row_sorted[-1]) + 1 if n else 0
    row = np.empty(n, dtype=np.int64)
    row[order] = row_sorted
    first = np.flatnonzero(new)
    out: dict[str, np.ndarray] = {"": t[first], "episode": e[first]}
    for c, fields in enumerate(d.values):
        if not fields:
            continue
        where = row[d.ch == c]
        for name, vals in fields.items():
            arr = np.zeros(count, dtype=bool) if vals.dtype == bool else np.full(count, np.nan)
            arr[where] = vals
            out[prefixes[c] + name] = arr
    return out


def float_array(values: np.ndarray) -> pa.Array:
    """A float64 array with NaN as null, sharing the values' memory (no pandas involved)."""
    data = np.ascontiguousarray(values, dtype=np.float64)
    valid = ~np.isnan(data)
    nulls = len(data) - int(np.count_nonzero(valid))
    bitmap = pa.py_buffer(np.packbits(valid, bitorder="little")) if nulls else None
    return pa.Array.from_buffers(pa.float64(), len(data), [bitmap, pa.py_buffer(data)], nulls)


def bool_array(values: np.ndarray) -> pa.Array:
    """A bool array (no pandas involved)."""
    bits = pa.py_buffer(np.packbits(np.asarray(values, dtype=bool), bitorder="little"))
    return pa.Array.from_buffers(pa.bool_(), len(values), [None, bits])


def to_batch(
    path: str, row_data: dict[str, np.ndarray], names: list[str], keep: set[str], synthesized: bool
) -> pa.RecordBatch:
    """The rows as a RecordBatch of the kept columns, in ``names`` order (null = not observed).

    Raises
    ------
    LogError
        A log time beyond the int64 range.
    """
    n = len(row_data[""])
    arrays, fields = [], []
    for name in names:
        if name not in keep or (name == "timestamp" and synthesized):
            continue
        if name == "timestamp":
            t = row_data[""]
            if n and int(t.max()) > np.iinfo(np.int64).max:
                raise LogError(path, "timestamp out of the int64 range")
            arr = int64_array(t.astype(np.int64))
        elif name == "episode":
            arr = int64_array(row_data["episode"])
        elif name in row_data:
            v = row_data[name]
            arr = bool_array(v) if v.dtype == bool else float_array(v)
        elif name in FLAG_COLUMNS:
            arr = bool_array(np.zeros(n, dtype=bool))
        else:
            arr = pa.nulls(n, pa.float64())
        arrays.append(arr)
        fields.append(name)
    return pa.RecordBatch.from_arrays(arrays, names=fields)


def unify(batches: list[pa.RecordBatch]) -> pa.Table:
    """One table of batches whose columns may have grown (a field first seen late)."""
    names: dict[str, pa.DataType] = {}
    for b in batches:
        for f in b.schema:
            names.setdefault(f.name, f.type)
    fixed = []
    for b in batches:
        cols = []
        for name, typ in names.items():
            if name in b.schema.names:
                cols.append(b.column(name))
            elif typ == pa.bool_():
                cols.append(bool_array(np.zeros(b.num_rows, dtype=bool)))
            else:
                cols.append(pa.nulls(b.num_rows, typ))
        fixed.append(pa.RecordBatch.from_arrays(cols, names=list(names)))
    return pa.Table.from_batches(fixed)


def combine(batches: list[pa.RecordBatch]) -> pa.RecordBatch:
    """The batches as one RecordBatch (columns unified)."""
    if len(batches) == 1:
        return batches[0]
    return unify(batches).combine_chunks().to_batches()[0]


__all__ = [
    "Decoded",
    "bool_array",
    "combine",
    "concat",
    "float_array",
    "rows",
    "tail",
    "tail_start",
    "to_batch",
    "unify",
]

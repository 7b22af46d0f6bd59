"""Decoding the JSON messages of one contract channel into columns, fast and exactly.

Two decoders give the same answer:

* the **reference** decoder parses every message with :func:`json.loads`
  (strict UTF-8) and checks every value: the contract's rules in Python;
* the **fast** decoder recognises the form cvatool and most writers produce,
  where every message of the batch has the same keys in the same order and no
  whitespace, e.g. ``{"episode":3,"xc":12.5,"yc":null}``.  One regular
  expression (RE2, in Arrow) checks every message against that template with
  JSON's exact number grammar; a message so checked is then read as a CSV
  line (`` k0 ,v0, k1 ,v1,...`` after a byte-for-byte :meth:`bytes.translate`)
  by Arrow's CSV parser, with exact types: never Python per value.

A batch the fast decoder does not recognise entirely goes to the reference
decoder, so a file is accepted or refused, with the same message, whichever
decoder ran.
"""

from __future__ import annotations

import dataclasses
import json
import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.csv as pacsv

from ..contract import FLAG_COLUMNS, NAME_RE
from ..errors import LogError
from ._batches import to_numpy
from .mcap import REWARD_FIELDS

NUMBER = r"-?(?:0|[1-9][0-9]*)(?:\.[0-9]+)?(?:[eE][+-]?[0-9]+)?"
"""A JSON number (RFC 8259), exactly."""
INTEGER = r"-?(?:0|[1-9][0-9]*)"
"""A JSON number without fraction or exponent."""
FAST_MIN = 64
"""Fewer messages than this go to the reference decoder (the fast one's fixed cost is higher)."""
_NEG_ZERO = float("-0")
"""``-0`` as JSON integer: the number field gets -0.0, the episode gets 0."""
_BIG_INT = 4000
"""Digits above which an integer literal is read as a float (Python limits int parsing)."""


def _json_int(text: str) -> int | float:
    if text == "-0":
        return _NEG_ZERO
    if len(text) > _BIG_INT:
        return float(text)
    return int(text)


def _number(v: Any) -> float:
    try:
        return float(v)
    except OverflowError:  # an integer literal beyond the float range
        return float("inf") if v > 0 else float("-inf")


@dataclass
class Topic:
    """A contract channel of a file: its index, topic, column prefix and decoder."""

    index: int
    topic: str
    prefix: str
    """``u.``, ``y.<agent>.``, ``truth.<object>.``, or ``""`` for ``/reward``."""
    decoder: ChannelDecoder = dataclasses.field(init=False)
    columns: dict[str, str] = dataclasses.field(default_factory=dict)

    def column(self, path: str, name: str) -> str:
        """The table column of a message field (checked once per field)."""
        col = self.columns.get(name)
        if col is None:
            if self.prefix == "":
                if name not in REWARD_FIELDS:
                    raise LogError(path, f"unexpected field {name!r} on /reward")
            elif not NAME_RE.match(name):
                raise LogError(path, f"bad field name {name!r} on {self.topic}")
            col = self.columns[name] = self.prefix + name
        return col


class ChannelDecoder:
    """Turns the messages of one contract channel into episode and field columns.

    Parameters
    ----------
    path : str
        The log, for messages.
    topic : str
        The channel's topic, for messages (``/reward`` has boolean flags).
    column : callable
        ``column(field) -> column name``; raises LogError for a field the
        channel may not have.
    """

    def __init__(self, path: str, topic: str, column: Callable[[str], str]) -> None:
        self.path = path
        self.topic = topic
        self.column = column
        self._patterns: dict[tuple[str, ...], str] = {}
        self.fast_min = FAST_MIN
        self.fast_batches = 0
        self.exact_batches = 0

    def _flag(self, field: str) -> bool:
        return self.topic == "/reward" and field in FLAG_COLUMNS

    def decode(self, payloads: pa.Array) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Decode a batch of messages.

        Parameters
        ----------
        payloads : pyarrow.Array of large_binary
            The messages, in order (no nulls).

        Returns
        -------
        episode : numpy.ndarray of int64
        fields : dict of str to numpy.ndarray
            Per message field, float64 (NaN = not observed) or bool (flags).

        Raises
        ------
        LogError
            A message that breaks the contract.
        """
        if len(payloads) == 0:
            return np.zeros(0, dtype=np.int64), {}
        fast = self._fast(payloads) if len(payloads) >= self.fast_min else None
        if fast is not None:
            self.fast_batches += 1
            return fast
        self.exact_batches += 1
        return self.reference(payloads.to_pylist())

    # -- reference decoder ------------------------------------------------------------

    def reference(self, messages: list[bytes]) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Decode with :func:`json.loads`, checking everything (the contract, in Python)."""
        n = len(messages)
        episodes: list[int] = []
        values: dict[str, list[Any]] = {}
        for i, raw in enumerate(messages):
            try:
                doc = json.loads(raw.decode("utf-8"), parse_int=_json_int)
            except (UnicodeDecodeError, ValueError) as err:
                raise LogError(self.path, f"a message on {self.topic} is not valid JSON") from err
            if type(doc) is not dict:
                raise LogError(self.path, f"a message on {self.topic} is not a JSON object")
            episode = doc.pop("episode", 0)
            if episode is _NEG_ZERO:
                episode = 0
            if type(episode) is not int:
                raise LogError(self.path, f"a message on {self.topic} has a non-integer episode")
            episodes.append(episode)
            for key, v in doc.items():
                slot = values.get(key)
                if slot is None:
                    self.column(key)
                    slot = values[key] = [None] * n
                slot[i] = v
        try:
            episode_arr = np.array(episodes, dtype=np.int64)
        except OverflowError as err:
            raise LogError(self.path, "episode out of the int64 range") from err
        out: dict[str, np.ndarray] = {}
        for field, vals in values.items():
            if self._flag(field):
                if not all(type(v) is bool for v in vals):
                    raise LogError(self.path, f"field {field!r} on {self.topic} is not a boolean")
                out[field] = np.array(vals, dtype=bool)
                continue
            if not all(type(v) in (int, float, type(None)) for v in vals):
                raise LogError(
                    self.path, f"column {self.column(field)!r}: a message value is not a number"
                )
            out[field] = np.array(
                [np.nan if v is None else _number(v) for v in vals], dtype=np.float64
            )
        return episode_arr, out

    # -- fast decoder -----------------------------------------------------------------

    def _template(self, first: bytes) -> tuple[str, ...] | None:
        """The key order of the batch's first message, if the fast decoder can use it."""
        try:
            doc = json.loads(first.decode("utf-8"))
        except (UnicodeDecodeError, ValueError):
            return None
        if type(doc) is not dict or not doc:
            return None
        keys = tuple(doc)
        for k in keys:
            if k != "episode" and not NAME_RE.match(k):
                return None
            if k != "episode":
                self.column(k)  # a bad field name fails here as in the reference decoder
        return keys

    def _pattern(self, keys: tuple[str, ...]) -> str:
        pat = self._patterns.get(keys)
        if pat is None:
            groups = []
            for k in keys:
                if k == "episode":
                    token = INTEGER
                elif self._flag(k):
                    token = "true|false"
                else:
                    token = f"{NUMBER}|null"
                groups.append(f'"{re.escape(k)}":(?:{token})')
            pat = self._patterns[keys] = "^\\{" + ",".join(groups) + "\\}$"
        return pat

    def _fast(self, payloads: pa.Array) -> tuple[np.ndarray, dict[str, np.ndarray]] | None:
        keys = self._template(payloads[0].as_py())
        if keys is None:
            return None
        if not pc.all(pc.match_substring_regex(payloads, self._pattern(keys))).as_py():
            return None
        # Every message now is exactly {"k0":v0,"k1":v1,...} with JSON tokens v: as CSV,
        # k0,v0,k1,v1,... one line per message, read by Arrow's CSV parser.
        n = len(payloads)
        offsets = np.frombuffer(payloads.buffers()[1], dtype=np.int64)
        first, last = int(offsets[payloads.offset]), int(offsets[payloads.offset + n])
        text = payloads.buffers()[2][first:last].to_pybytes().translate(_TO_CSV)
        names = [f"{kind}{i}" for i in range(len(keys)) for kind in ("k", "v")]
        types = {
            f"v{i}": pa.int64() if k == "episode" else pa.bool_() if self._flag(k) else pa.float64()
            for i, k in enumerate(keys)
        }
        try:
            table = pacsv.read_csv(
                pa.py_buffer(text),
                read_options=pacsv.ReadOptions(column_names=names, block_size=1 << 20),
                parse_options=pacsv.ParseOptions(quote_char=False, escape_char=False),
                convert_options=pacsv.ConvertOptions(
                    include_columns=list(types),
                    column_types=types,
                    null_values=["null"],
                    true_values=["true"],
                    false_values=["false"],
                    strings_can_be_null=False,
                    quoted_strings_can_be_null=False,
                ),
            )
        except (pa.ArrowInvalid, OverflowError):  # out of range: the reference decoder says how
            return None
        if table.num_rows != n:
            return None
        episode = np.zeros(n, dtype=np.int64)
        fields: dict[str, np.ndarray] = {}
        for i, k in enumerate(keys):
            col = table.column(f"v{i}")
            if k == "episode":
                episode = to_numpy(col)
            else:  # (nulls as NaN; flags are never null here)
                fields[k] = to_numpy(col)
        return episode, fields


_TO_CSV = bytes.maketrans(b':}{"', b",\n  ")
"""A checked message to a CSV line, byte for byte: ``:`` separates too, ``}`` ends the
line, ``{`` and ``"`` become spaces (inside the key fields, which are not converted)."""


__all__ = ["INTEGER", "NUMBER", "ChannelDecoder", "Topic"]

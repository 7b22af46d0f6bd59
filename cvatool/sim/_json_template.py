"""JSON message templates: a message's text split at its slots, filled a block of rows at once.

A template is made once from a dict builder's message for sentinel values
(:func:`sentinel`, and the stamp :data:`T_SENTINEL`): its ``json.dumps`` text
is cut where the sentinels are.  Filling it joins the constant parts with the
block's columns as JSON numbers (:mod:`cvatool.io.json_text`), with Arrow's
string kernels, never a Python loop over rows.
"""

from __future__ import annotations

import json
import re
from collections.abc import Mapping
from typing import Any

import pyarrow as pa
from numpy.typing import NDArray

from ..io import json_text as jt

__all__ = ["COMPACT", "DIGITS", "NSEC", "SEC", "T_SENTINEL", "Template", "sentinel"]

SEC, NSEC = 987_654_321, 123_456_789
T_SENTINEL = SEC * 1_000_000_000 + NSEC
"""The stamp sentinel: seconds and nanoseconds that no message has otherwise."""
DIGITS: dict[str, int] = {"metre": 6, "quaternion": 9, "pixel": 4}
"""Decimals of the display topics' numbers, by kind: positions to 1 um, rotations' quaternion
components to 1e-9, image coordinates to 1e-4 pixel (far below what a panel can show, and
below float32, which Foxglove draws with).  The exact values are the log's own topics
(``/truth/<object>``, ``/obs/<agent>``)."""
COMPACT = (",", ":")
"""JSON without the spaces after separators: a tenth of the bytes of a /tf message."""


def sentinel(k: int) -> float:
    """A float whose ``repr`` appears nowhere else in a message: (k + 0.5) * 1e300."""
    return (int(k) + 0.5) * 1e300


class Template:
    """A message's JSON text, split at its slots into constant parts.

    ``fill`` joins the parts with a block's columns as JSON numbers
    (:mod:`cvatool.io.json_text`), every row at once: the stamps as integers,
    the other slots at the decimals :data:`DIGITS` gives their kind.
    """

    def __init__(
        self,
        message: Any,
        slots: Mapping[str, str],
        text: str | None = None,
        ints: frozenset[str] = frozenset({"sec", "nsec"}),
        digits: Mapping[str, int] | None = None,
    ) -> None:
        """Split ``message``'s JSON text (or ``text``) at its sentinels.

        ``slots`` maps each sentinel's text to the name of the column it stands
        for; ``digits`` each float slot's name to its decimals (default: pixels).
        """
        self.digits = dict(digits or {})
        text = json.dumps(message, separators=COMPACT) if text is None else text
        pattern = "|".join(re.escape(k) for k in sorted(slots, key=len, reverse=True))
        self.parts: list[str] = []
        self.names: list[str] = []
        self.ints = ints
        pos = 0
        for m in re.finditer(rf"(?<![\d.])(?:{pattern})(?![\d.e])", text):
            self.parts.append(text[pos : m.start()])
            self.names.append(slots[m.group(0)])
            pos = m.end()
        self.parts.append(text[pos:])
        for i, name in enumerate(self.names):  # a float slot's exponent is constant text
            if name not in ints:
                self.parts[i + 1] = f"e-{self.digits_of(name)}" + self.parts[i + 1]

    def digits_of(self, name: str) -> int:
        """The decimals of float slot ``name`` (default: a pixel's)."""
        return self.digits.get(name, DIGITS["pixel"])

    def fill(self, values: Mapping[str, NDArray[Any]], n: int) -> pa.Array:
        """The ``n`` messages (binary) of rows whose slot values are given (an array per name).

        The values must be finite (a message has no NaN).
        """
        texts = {
            k: jt.int_text(values[k])
            if k in self.ints
            else jt.fixed_mantissa(values[k], self.digits_of(k))
            for k in set(self.names)
        }
        return self.join(texts, n)

    def join(self, texts: Mapping[str, pa.Array], n: int) -> pa.Array:
        """The ``n`` messages of rows whose slots' texts are given (an array per name).

        An integer slot's text is :func:`~cvatool.io.json_text.int_text`'s; a float
        slot's is :func:`~cvatool.io.json_text.fixed_mantissa`'s at its
        :meth:`digits_of` (the exponent is in the template's text).
        """
        if not self.names:
            return pa.array([self.parts[0].encode()] * n, type=pa.binary())
        return jt.join_text(self.parts, [texts[k] for k in self.names])

"""JSON text of whole numpy columns with Arrow: numbers, and messages joined from a template.

The MCAP writer's contract channels and the simulator's Foxglove topics build
their JSON messages a block of rows at a time with these: a message is its
template's constant parts joined with its columns' JSON numbers, row by row
(Arrow's string kernels, which let go of the GIL), never a Python loop.

A float is written as Arrow's shortest round-trip text (``json.loads`` gives
back the same double); a whole number in -1024..1024 as the integer
(``1``, ``-3``) and ``-0.0`` as ``-0.0`` (Arrow writes ``-0``, which JSON
readers take for the integer 0).
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from ..errors import LogError
from ._pool import POOL

__all__ = ["fixed_mantissa", "fixed_text", "float_text", "int_text", "join_text"]

_SMALL = 1024


@functools.cache
def _small_text() -> pa.Array:
    """The text of every integer in -1024..1024 (commands, rewards, episodes are mostly such)."""
    return pa.array([str(i) for i in range(-_SMALL, _SMALL + 1)])


def int_text(values: np.ndarray) -> pa.Array:
    """JSON text of integer values (a table lookup when they are all small).

    Examples
    --------
    >>> int_text(np.array([3, -2, 10**12])).to_pylist()
    ['3', '-2', '1000000000000']
    """
    values = np.asarray(values, dtype=np.int64)
    if len(values) and -_SMALL <= values.min() and values.max() <= _SMALL:
        return pc.take(_small_text(), pa.array(values + _SMALL), memory_pool=POOL)
    return pc.cast(pa.array(values), pa.string(), memory_pool=POOL)


def float_text(path: str, name: str, values: np.ndarray) -> pa.Array:
    """JSON numbers of a float column: shortest round trip, null where NaN.

    Raises
    ------
    LogError
        On an infinite value (JSON has none), naming ``path`` and the column ``name``.

    Examples
    --------
    >>> float_text("x", "c", np.array([0.1, 2.0, -0.0, np.nan])).to_pylist()
    ['0.1', '2', '-0.0', None]
    """
    values = np.asarray(values, dtype=np.float64)
    if np.isinf(values).any():
        raise LogError(path, f"column {name!r} has infinite values (JSON has no infinity)")
    small = np.abs(values) <= _SMALL
    whole = small & (values == np.rint(values))
    if whole.all():  # the same text as the cast ("1", "-1", "0"), by lookup
        text = pc.take(_small_text(), pa.array(values.astype(np.int64) + _SMALL), memory_pool=POOL)
    else:
        text = pc.cast(pa.array(values, from_pandas=True), pa.string(), memory_pool=POOL)
    negzero = (values == 0) & np.signbit(values)
    if negzero.any():
        text = pc.if_else(pa.array(negzero), pa.scalar("-0.0"), text, memory_pool=POOL)
    return text


def fixed_mantissa(values: np.ndarray, digits: int) -> pa.Array:
    """The integers ``round(v * 10^digits)`` of a float column as text, null where NaN.

    Followed by ``e-<digits>`` they are the JSON numbers of :func:`fixed_text`;
    a message template that carries the exponent in its constant text
    (:class:`cvatool.sim._json_template.Template`) joins these directly, one
    kernel fewer per column.  Integers beyond ``2^53`` (where a double holds
    only whole numbers) are written exactly from the double, in Python.

    Raises
    ------
    ValueError
        On an infinite value, or ``digits`` outside 0..15.

    Examples
    --------
    >>> fixed_mantissa(np.array([-0.4165372, 2.0, np.nan]), 6).to_pylist()
    ['-416537', '2000000', None]
    """
    if not 0 <= digits <= 15:
        raise ValueError(f"digits {digits} outside 0..15")
    values = np.asarray(values, dtype=np.float64)
    if np.isinf(values).any():
        raise ValueError("infinite values have no JSON form")
    nan = np.isnan(values)
    with np.errstate(over="ignore"):  # an overflow to inf is refused below
        scaled = np.rint(np.where(nan, 0.0, values) * 10.0**digits)
    mask = nan if nan.any() else None
    if len(scaled) and np.abs(scaled).max() >= 2.0**53:  # rare: out of int64's exact range
        if np.isinf(scaled).any():
            raise ValueError(f"values too large for {digits} decimals")
        pairs = zip(scaled.tolist(), nan.tolist(), strict=True)
        text = [None if m else str(int(x)) for x, m in pairs]
        return pa.array(text, type=pa.string())
    return pc.cast(pa.array(scaled.astype(np.int64), mask=mask), pa.string(), memory_pool=POOL)


def fixed_text(values: np.ndarray, digits: int) -> pa.Array:
    """JSON numbers of a float column rounded to ``digits`` decimals, null where NaN.

    Written as an integer and an exponent (``-416537e-6`` for -0.416537 at 6
    digits: a JSON number, read as the double nearest to it): a third of the
    time of the shortest round-trip text, and shorter.  For display values,
    whose exact numbers are kept elsewhere.  The integer is
    :func:`fixed_mantissa`'s, and so are the errors.

    Examples
    --------
    >>> fixed_text(np.array([-0.4165372, 2.0, 0.0, np.nan]), 6).to_pylist()
    ['-416537e-6', '2000000e-6', '0e-6', None]
    """
    return pc.binary_join_element_wise(
        fixed_mantissa(values, digits), pa.scalar(f"e-{digits}"), pa.scalar(""), memory_pool=POOL
    )


def join_text(parts: list[str], texts: list[pa.Array]) -> pa.Array:
    """``parts[0] + texts[0] + parts[1] + ... + parts[-1]`` row by row, as binary.

    ``parts`` has one more entry than ``texts``; a null text is written ``null``.

    Examples
    --------
    >>> join_text(['{"a":', "}"], [pa.array(["1", None])]).to_pylist()
    [b'{"a":1}', b'{"a":null}']
    """
    if len(parts) != len(texts) + 1:
        raise ValueError(f"{len(parts)} parts for {len(texts)} texts: need one more part")
    args: list[Any] = []
    for part, text in zip(parts, texts, strict=False):
        args += [pa.scalar(part), text]
    args += [pa.scalar(parts[-1]), pa.scalar("")]
    out = pc.binary_join_element_wise(
        *args, null_handling="replace", null_replacement="null", memory_pool=POOL
    )
    return out.cast(pa.binary())  # a view: same layout

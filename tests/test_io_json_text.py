"""JSON text of numpy columns: every number parses back to what it stands for."""

from __future__ import annotations

import json

import numpy as np
import pyarrow as pa
import pytest

from cvatool.errors import LogError
from cvatool.io.json_text import fixed_mantissa, fixed_text, float_text, int_text, join_text

RNG = np.random.default_rng(7)
VALUES = np.concatenate(
    [
        RNG.uniform(-3, 3, 2000),
        RNG.normal(0, 1e-7, 200),  # rounds to 0 or to a few quanta
        [0.0, -0.0, 1.0, -1.0, 0.5, 1e-4, 0.00005, -0.00005, 123456.789],
    ]
)


def test_float_text_round_trips_every_double():
    out = float_text("x", "c", VALUES).to_pylist()
    back = np.array([json.loads(t) for t in out], dtype=np.float64)
    assert np.array_equal(back, VALUES)  # the same doubles, bit for bit
    assert np.array_equal(np.signbit(back), np.signbit(VALUES))  # -0.0 stays negative


@pytest.mark.parametrize("digits", [0, 4, 6, 9])
def test_fixed_text_is_the_value_rounded_to_its_digits(digits):
    out = fixed_text(VALUES, digits).to_pylist()
    back = np.array([json.loads(t) for t in out], dtype=np.float64)
    # the nearest multiple of 10^-digits, computed independently in decimal
    want = np.array([float(f"{round(v * 10**digits)}e-{digits}") for v in VALUES.tolist()])
    assert np.array_equal(back, want)
    assert np.all(np.abs(back - VALUES) <= 0.5 * 10.0**-digits * (1 + 1e-9))


def test_fixed_text_nulls_nan_and_stays_exact_when_large():
    assert fixed_text(np.array([1.5, np.nan]), 3).to_pylist() == ["1500e-3", None]
    big = np.array([1e12, 0.1, -3.3e20])  # beyond 2^53 once scaled: past int64's exact casts
    assert [json.loads(t) for t in fixed_text(big, 6).to_pylist()] == [1e12, 0.1, -3.3e20]
    assert fixed_mantissa(np.array([2.0**60, np.nan]), 0).to_pylist() == [str(2**60), None]
    with pytest.raises(ValueError, match="too large"):
        fixed_text(np.array([1e300]), 15)
    with pytest.raises(ValueError, match="infinite"):
        fixed_text(np.array([np.inf]), 3)
    with pytest.raises(ValueError, match="digits"):
        fixed_text(np.array([1.0]), 16)


def test_int_text_and_float_text_errors():
    ints = np.array([0, -1024, 1024, 1025, -(2**62)])
    assert [json.loads(t) for t in int_text(ints).to_pylist()] == ints.tolist()
    with pytest.raises(LogError, match="c.*infinite"):
        float_text("log.mcap", "c", np.array([1.0, -np.inf]))


def test_join_text_writes_parts_between_the_texts():
    out = join_text(['{"a":', ',"b":', "}"], [pa.array(["1", None]), pa.array(["2e-1", "3"])])
    assert [json.loads(m) for m in out.to_pylist()] == [{"a": 1, "b": 0.2}, {"a": None, "b": 3}]
    with pytest.raises(ValueError, match="one more part"):
        join_text(["{", "}"], [])

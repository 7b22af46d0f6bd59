"""The short version of ``make fuzz`` (tests/fuzz_logs.py): a few mutated files, every command."""

from __future__ import annotations

import numpy as np
import pytest
from fuzz_logs import KINDS, classify_run, fuzz, mutate, report


@pytest.mark.parametrize("kind", KINDS)
def test_each_mutation_changes_the_bytes_and_is_seeded(kind: str) -> None:
    data = bytes(range(256)) * 64
    one = mutate(data, np.random.default_rng(3), kind)
    assert one != data
    assert one == mutate(data, np.random.default_rng(3), kind)
    if kind in ("flip", "zero"):
        assert len(one) == len(data)
    else:
        assert (len(one) < len(data)) == (kind == "cut")


def test_the_outcomes_are_told_apart() -> None:
    assert classify_run(0, "") == "ok"
    assert classify_run(1, "cvatool: error: x.mcap: truncated\n") == "clean error"
    assert (
        classify_run(1, "Traceback (most recent call last):\n  ...\nValueError: x\n") == "traceback"
    )
    assert classify_run(1, "ValueError: x\n") == "traceback"  # not the one-line form
    assert classify_run(-11, "") == "traceback"
    assert classify_run(None, "") == "hang"


def test_a_few_mutated_logs_through_every_reading_command() -> None:
    results = fuzz(runs=3, seed=17, jobs=2, timeout=120.0, keep=None)
    assert len(results) >= 3 * 2
    bad = [r for r in results if r.outcome in ("traceback", "hang")]
    assert not bad, report(results)

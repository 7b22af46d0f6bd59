"""The batch runner: argument order, one failure never stops the rest, globs."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from cvatool.errors import LogError
from cvatool.jobs.batch import expand_paths, run_ordered


def _slow_square(item: str) -> int:
    # Later items finish first, so the order of results is tested, not luck.
    value = int(item)
    time.sleep(0.05 * (4 - value) if value < 4 else 0)
    if value == 2:
        raise LogError(item, "bad log")
    return value * value


@pytest.mark.parametrize("jobs", [1, 2])
def test_outcomes_follow_argument_order_and_failures_are_isolated(jobs: int) -> None:
    items = ["0", "1", "2", "3", "4"]
    ticks: list[tuple[int, int]] = []
    outcomes = list(
        run_ordered(_slow_square, items, jobs=jobs, on_done=lambda d, t: ticks.append((d, t)))
    )
    assert [o.item for o in outcomes] == items
    assert [o.value for o in outcomes] == [0, 1, None, 9, 16]
    assert [o.ok for o in outcomes] == [True, True, False, True, True]
    assert outcomes[2].error == "2: bad log"
    assert len(ticks) == len(items) and all(t == len(items) for _, t in ticks)


def test_expand_paths_sorts_glob_matches_and_keeps_unmatched(tmp_path: Path) -> None:
    for name in ["b.mcap", "a.mcap", "c.parquet"]:
        (tmp_path / name).write_bytes(b"")
    got = expand_paths([str(tmp_path / "*.mcap"), "-", str(tmp_path / "none*.mcap")])
    assert got == [
        str(tmp_path / "a.mcap"),
        str(tmp_path / "b.mcap"),
        "-",
        str(tmp_path / "none*.mcap"),
    ]

"""The Table 4 reproduction runs end to end (slow: simulation, identification, learning)."""

from __future__ import annotations

from pathlib import Path

import pytest

from cvatool.reproduce.learning import reproduce_learning
from cvatool.reproduce.paper import PAPER_TABLE4


@pytest.mark.slow
def test_reproduction_rows_carry_ours_beside_the_paper(tmp_path: Path) -> None:
    rep = reproduce_learning(
        tasks=("shoot",), episodes=400, eval_episodes=100, seeds=(0, 1), work_dir=tmp_path
    )
    policies = [r["policy"] for r in rep.rows]
    assert policies[:3] == ["oracle", "scripted", "random"]
    learned = [r for r in rep.rows if r["policy"] not in ("oracle", "random", "scripted")]
    assert {r["state"] for r in learned} == {"current", "cva"}
    for r in learned:
        assert r["paper"] == PAPER_TABLE4[("shoot", r["state"])]
        assert 0.0 <= r["ci_low"] <= r["success_rate"] <= r["ci_high"] <= 1.0
        assert Path(r["qtable"]).exists()
    assert (tmp_path / "models-shoot-1" / "ball.json").exists()
    pooled = {r["policy"]: r for r in rep.pooled}
    assert pooled["oracle"]["episodes"] == 200 and pooled["oracle"]["seeds"] == [0, 1]
    assert pooled["oracle"]["success_rate"] > pooled["random"]["success_rate"]

"""Shared, generic test fixtures (keep this file small; add fixtures, don't change them)."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from cvatool.contract import Log


@pytest.fixture(autouse=True)
def _plain_terminal(monkeypatch: pytest.MonkeyPatch) -> None:
    """rich output without colours or terminal tricks, in every test."""
    monkeypatch.setenv("TTY_COMPATIBLE", "0")
    monkeypatch.delenv("FORCE_COLOR", raising=False)


SHARED_HINT = "set CVATOOL_SHARED, or put the shared folder beside the repository (../shared)"


def shared_dir() -> Path | None:
    """The shared material: ``$CVATOOL_SHARED``, else ``<repo>/../shared``; None if absent."""
    env = os.environ.get("CVATOOL_SHARED")
    path = Path(env) if env else Path(__file__).resolve().parents[1].parent / "shared"
    return path if path.is_dir() else None


def shared_path(*parts: str) -> Path:
    """A path inside the shared material; the calling test is skipped, saying why, if absent."""
    base = shared_dir()
    if base is None:
        pytest.skip(f"shared data not found ({SHARED_HINT})")
    path = base.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"{path} not found ({SHARED_HINT})")
    return path


def build_log(rows: int = 12, *, episodes: int = 2, timestamps: bool = True, seed: int = 0) -> Log:
    """A small contract log: u.v, u.phi, y.ball.{xc,yc} with NaN, reward, done.

    Episodes are contiguous blocks; timestamps restart at 0 in each episode
    (10 ms steps), so they increase within an episode only.
    """
    rng = np.random.default_rng(seed)
    episode = np.repeat(np.arange(episodes), -(-rows // episodes))[:rows].astype(np.int64)
    table: dict[str, np.ndarray] = {}
    if timestamps:
        step = np.concatenate([np.arange((episode == e).sum()) for e in range(episodes)])
        table["timestamp"] = (step * 10_000_000 + 1_000).astype(np.int64)
    table["episode"] = episode
    table["u.v"] = rng.integers(-1, 2, rows).astype(np.float64)
    table["u.phi"] = rng.integers(-1, 2, rows).astype(np.float64)
    for name in ("xc", "yc"):
        y = rng.normal(160.0, 40.0, rows)
        y[rng.random(rows) < 0.25] = np.nan
        table[f"y.ball.{name}"] = y
    table["reward"] = rng.normal(size=rows)
    done = np.zeros(rows, dtype=bool)
    done[np.r_[np.flatnonzero(np.diff(episode)), rows - 1]] = True
    table["done"] = done
    return Log(table=pd.DataFrame(table), metadata={"origin": "test"}, source="<test>")


@pytest.fixture
def make_log() -> Callable[..., Log]:
    """``make_log(rows=12, episodes=2, timestamps=True, seed=0) -> Log`` (see :func:`build_log`)."""
    return build_log

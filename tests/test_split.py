"""Row-range splitting of one log: the merged parts equal one pass."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from cvatool import io
from cvatool.contract import Log
from cvatool.ident import Model
from cvatool.jobs.batch import run_ordered
from cvatool.jobs.pipeline import identify_path
from cvatool.jobs.split import anchor_ranges, identify_split


def _log(seed: int, steps: int = 3000) -> Log:
    rng = np.random.default_rng(seed)
    a = np.array([[0.7, 0.3], [-0.2, 0.6]])
    u = rng.choice([-1.0, 0.0, 1.0], size=(steps, 2))
    x = np.zeros(2)
    y = np.empty((steps, 3))
    c = rng.normal(size=(3, 2))
    for t in range(steps):
        y[t] = c @ x + 0.1 * rng.standard_normal(3) + 50.0
        x = a @ x + u[t] + 0.1 * rng.standard_normal(2)
    episode = np.zeros(steps, np.int64)
    # Episode boundaries and NaN gaps right at the edges of a 3-way split (1000, 2000).
    episode[1000:] = 1
    episode[2003:] = 2
    y[1995:2001, 1] = np.nan
    y[997:999, 0] = np.nan
    y[2500:2600] = np.nan
    return Log(
        table=pd.DataFrame(
            {"episode": episode, "u.a": u[:, 0], "u.b": u[:, 1],
             **{f"y.obj.f{j}": y[:, j] for j in range(3)},
             "y.two.g": y[:, 0] * 2 + y[:, 2]}
        ),
        metadata={"cvatool.contract": "1"},
    )  # fmt: skip


@pytest.fixture(scope="module")
def log_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("split") / "one.parquet"
    io.write_log(_log(0), path)
    return path


def _same_model(got: Model, want: Model) -> None:
    assert (got.l, got.n, got.n_samples) == (want.l, want.n, want.n_samples)
    rel: dict[str, Any] = dict(rtol=1e-10, atol=1e-12)
    for g, w in zip(got.search, want.search, strict=True):
        assert (g.l, g.n, g.n_windows) == (w.l, w.n, w.n_windows)
        np.testing.assert_allclose([g.log_det_R, g.aic], [w.log_det_R, w.aic], **rel)
    np.testing.assert_allclose(got.noise_covariance, want.noise_covariance, **rel)
    np.testing.assert_allclose(got.canonical_correlations, want.canonical_correlations, **rel)
    eig = [np.sort_complex(np.linalg.eigvals(d.A)) for d in (got, want)]
    np.testing.assert_allclose(eig[0], eig[1], **rel)


def test_anchor_ranges_cover_every_row_once() -> None:
    assert anchor_ranges(10, 3) == [(0, 3), (3, 7), (7, 10)]
    assert anchor_ranges(2, 5) == [(0, 1), (1, 2)]


@pytest.mark.parametrize("parts", [2, 3, 7])
def test_split_equals_one_pass_with_gaps_and_episode_edges(log_path: Path, parts: int) -> None:
    one = identify_path(str(log_path))
    split = identify_split(str(log_path), parts)
    assert [a.agent for a in split.agents] == [a.agent for a in one.agents] == ["obj", "two"]
    for got, want in zip(split.agents, one.agents, strict=True):
        assert got.model is not None and want.model is not None
        _same_model(got.model, want.model)


def test_split_in_worker_processes(log_path: Path) -> None:
    one = identify_path(str(log_path), agents=["obj"])
    split = identify_split(str(log_path), 4, agents=["obj"], jobs=2)
    _same_model(split.agents[0].model, one.agents[0].model)  # type: ignore[arg-type]


def test_dask_local_cluster_equals_local(log_path: Path, tmp_path: Path) -> None:
    pytest.importorskip("dask.distributed")
    second = tmp_path / "two.mcap"
    io.write_log(_log(1), second)
    items = [str(log_path), str(second)]
    local = [o.value for o in run_ordered(identify_path, items, jobs=1)]
    remote = [o.value for o in run_ordered(identify_path, items, jobs=2, executor="dask")]
    for lo, re_ in zip(local, remote, strict=True):
        assert lo is not None and re_ is not None and lo.log == re_.log
        for a, b in zip(lo.agents, re_.agents, strict=True):
            assert a.model is not None and b.model is not None
            assert io.model_to_dict(a.model) == io.model_to_dict(b.model)
    split = identify_split(str(log_path), 3, executor="dask", jobs=2)
    for got, want in zip(split.agents, local[0].agents, strict=True):  # type: ignore[union-attr]
        _same_model(got.model, want.model)  # type: ignore[arg-type]

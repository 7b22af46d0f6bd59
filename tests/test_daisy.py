"""Real recorded data (DaISy dryer and ballbeam, copied from ../shared/data/daisy)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cvatool import io
from cvatool.contract import Log
from cvatool.ident import Model, SearchOptions, identify_log
from cvatool.ident.predict import prediction_table

DATA = Path(__file__).parent / "data"


@pytest.mark.parametrize(("name", "bound"), [("dryer", 0.1), ("ballbeam", 0.1)])
def test_fit_first_half_predicts_second_half(name: str, bound: float) -> None:
    log = io.read_log(DATA / f"{name}.parquet")
    half = len(log.table) // 2
    first = Log(log.table.iloc[:half].reset_index(drop=True), log.metadata, log.source)
    second = Log(log.table.iloc[half:].reset_index(drop=True), log.metadata, log.source)
    ((agent, ident),) = identify_log(first, options=SearchOptions(procedure="aic")).items()
    assert not isinstance(ident, Exception)
    assert 2 <= ident.n <= 6  # the literature reports 4 (dryer) and 2 (ballbeam)
    model = Model.of(ident, log.source)
    pred = prediction_table(model, second)
    col = model.outputs[0]
    err = pred[f"err.{col[2:]}"].to_numpy()
    ok = np.isfinite(err)
    assert ok.sum() == len(second.table) - ident.l  # every step with a full past is predicted
    # Held-out one-step error far below the output's own spread (an independent check of fit).
    assert np.sqrt(np.mean(err[ok] ** 2)) < bound * np.std(pred[col].to_numpy()[ok])


@pytest.mark.parametrize(
    ("name", "n", "m", "q"),
    [
        ("dryer", 1000, 1, 1),
        ("ballbeam", 1000, 1, 1),
        ("cd_player_arm", 2048, 2, 2),
        ("glassfurnace", 1247, 3, 6),
    ],
)
def test_the_four_sets_ship_with_the_repository(name: str, n: int, m: int, q: int) -> None:
    # bench/bench_daisy.py (make bench) reads them from here: no shared folder needed
    log = io.read_log(DATA / f"{name}.parquet")
    (agent,) = log.agents
    assert (len(log.table), len(log.inputs), len(log.outputs(agent))) == (n, m, q)

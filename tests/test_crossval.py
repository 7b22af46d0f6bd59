"""Cross-validation by episodes (l_rule cv-1se): exact held-out errors, known systems."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from cvatool import io
from cvatool.cli import app
from cvatool.contract import Log
from cvatool.errors import OptionError
from cvatool.ident import Identification, crossval
from cvatool.ident.agents import identify_log, log_chunks
from cvatool.ident.bootstrap import bootstrap
from cvatool.ident.episodes import accumulate_episodes
from cvatool.ident.options import SearchOptions
from cvatool.ident.procedure import search
from cvatool.jobs.split import identify_split


def _log(order: int, episodes: int = 5, steps: int = 600, seed: int = 0) -> Log:
    """One output of an innovation-form system of the given order, two white inputs.

    ``x(t+1) = A x + B u + K e``, ``y = C x + e`` with ``A - K C`` nilpotent, so the
    best one-step predictor uses exactly ``order`` past frames.
    """
    rng = np.random.default_rng(seed)
    a = {1: np.array([[0.8]]), 2: np.array([[1.5, -0.7], [1.0, 0.0]])}[order]
    b = {1: np.array([[1.0, 0.5]]), 2: np.array([[1.0, 0.5], [0.0, 0.0]])}[order]
    k = {1: np.array([0.8]), 2: np.array([1.5, 1.0])}[order]  # A - K C nilpotent
    c = np.zeros((1, order))
    c[0, 0] = 1.0
    parts = []
    for e in range(episodes):
        u = rng.standard_normal((steps, 2))
        x = np.zeros(order)
        y = np.empty(steps)
        for t in range(steps):
            noise = 0.1 * rng.standard_normal()
            y[t] = (c @ x)[0] + noise
            x = a @ x + b @ u[t] + k * noise
        parts.append(pd.DataFrame({"episode": e, "u.a": u[:, 0], "u.b": u[:, 1], "y.s.v": y}))
    return Log(pd.concat(parts, ignore_index=True), {"cvatool.contract": "1"})


def test_heldout_error_equals_the_direct_prediction_of_the_left_out_episode() -> None:
    log = _log(2, episodes=4, steps=400)
    opts = SearchOptions(l_max=2)
    ep = accumulate_episodes(log_chunks(log), options=opts)
    arr = ep.agents["s"]
    scores = crossval.heldout_scores(arr, opts, 2, 2, ns=[1, 2, 3])
    t = log.table
    for fi, f in enumerate(ep.episodes.tolist()):
        w = (ep.episodes != f).astype(np.int64)
        for j, n in enumerate(scores.ns):
            model = search(arr.total(w), SearchOptions(l=2, n=n, l_max=2), agent="s")
            rows = t[t["episode"] == f]
            u, y = rows[["u.a", "u.b"]].to_numpy(), rows[["y.s.v"]].to_numpy()
            errs = []
            for s in range(2, len(rows) - 1):  # windows valid at l = k = 2: rows s-2 .. s+1
                p = np.concatenate([u[s - 1], u[s - 2], y[s - 1], y[s - 2]])
                mu = model.estimator[:n] @ (p - model.past_mean)
                pred = model.output_mean + model.C @ mu + model.D @ (u[s] - model.input_mean)
                errs.append(y[s] - pred)
            e = np.array(errs)
            direct = np.linalg.slogdet(e.T @ e / len(e))[1]
            np.testing.assert_allclose(scores.per_fold[fi, j], direct, rtol=1e-8)
            assert scores.weights[fi] == len(e)


def _one(log: Log, opts: SearchOptions) -> Identification:
    got = identify_log(log, options=opts)["s"]
    assert isinstance(got, Identification), got
    return got


def test_cv_1se_finds_the_order_a_known_system_needs() -> None:
    # One output: l = 1 holds at most n = 1 state, so the second-order system needs l = 2,
    # and a third frame adds nothing; the first-order one is complete at l = 1.
    opts = SearchOptions(l_rule="cv-1se", l_max=4)
    second = _one(_log(2), opts)
    assert (second.l, second.n) == (2, 2), second.notes
    assert "not more than its standard error" in second.notes[-1]
    first = _one(_log(1, seed=1), opts)
    assert (first.l, first.n) == (1, 1), first.notes


def test_cv_1se_without_enough_episodes_keeps_l_and_takes_the_aic_order() -> None:
    opts = SearchOptions(l_rule="cv-1se", l_max=3)
    one = _one(_log(2, episodes=1, steps=2000), opts)
    assert one.l == 1 and "not compared" in one.notes[-1] and "n by AIC" in one.notes[-1]
    two = _one(_log(2, episodes=2, steps=1000), opts)
    assert two.l == 1 and "too few episodes to compare (2 < 3)" in two.notes[-1]


def test_cv_1se_needs_episodes_and_is_not_split_by_rows(tmp_path: object) -> None:
    log = _log(2, episodes=3, steps=300)
    opts = SearchOptions(l_rule="cv-1se", l_max=2)
    ep = accumulate_episodes(log_chunks(log), options=opts)
    with pytest.raises(OptionError, match="episode by episode"):
        search(ep.total().stats["s"], opts, agent="s")
    path = f"{tmp_path}/log.parquet"
    io.write_log(log, path)
    with pytest.raises(OptionError, match="whole episodes"):
        identify_split(path, 2, options=opts)
    # The bootstrap folds over the episodes each replicate drew.
    boot = bootstrap(ep, opts, replicates=4, seed=0)
    assert all(f is not None for f in boot.agents["s"].fits)
    res = CliRunner().invoke(
        app, ["identify", path, "--l-rule", "cv-1se", "--l-max", "2", "--json"]
    )
    assert res.exit_code == 0, res.output

"""Per-episode statistics and the episode bootstrap: exact sums, refits, seeds, summaries, CLI."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from cvatool import io
from cvatool.classify import DEFAULT_PROTOTYPES, classify_point
from cvatool.classify.bootstrap import summarize_bootstrap
from cvatool.classify.plot import plot_classification
from cvatool.cli import app
from cvatool.contract import Log
from cvatool.errors import OptionError
from cvatool.ident import Identification
from cvatool.ident.agents import accumulate_agents, identify_log, log_chunks, search_agents
from cvatool.ident.bootstrap import AgentBootstrap, ReplicateFit, bootstrap, resample_weights
from cvatool.ident.episodes import accumulate_episodes
from cvatool.ident.options import SearchOptions
from cvatool.jobs.pipeline import bootstrap_path

OPTS = SearchOptions(l_max=3)
REL: dict[str, Any] = {"rtol": 1e-10, "atol": 1e-12}


def _log(seed: int = 0, episodes: Sequence[int] = (0, 1, 2, 3, 4), steps: int = 500) -> Log:
    """A second-order system with two inputs, NaN gaps, and episodes of different lengths."""
    rng = np.random.default_rng(seed)
    a = np.array([[0.7, 0.3], [-0.2, 0.6]])
    c = rng.normal(size=(3, 2))
    parts = []
    for i, e in enumerate(episodes):
        t = steps + 37 * i
        u = rng.choice([-1.0, 0.0, 1.0], size=(t, 2))
        x = rng.normal(size=2)
        y = np.empty((t, 3))
        for j in range(t):
            y[j] = c @ x + 0.1 * rng.standard_normal(3) + 50.0
            x = a @ x + u[j] + 0.1 * rng.standard_normal(2)
        y[rng.integers(0, t - 10) :][:4, i % 3] = np.nan
        parts.append(
            pd.DataFrame(
                {
                    "episode": e,
                    "u.a": u[:, 0],
                    "u.b": u[:, 1],
                    **{f"y.obj.f{k}": y[:, k] for k in range(3)},
                    "y.two.g": y[:, 0] - y[:, 2],
                }
            )
        )
    return Log(table=pd.concat(parts, ignore_index=True), metadata={"cvatool.contract": "1"})


@pytest.fixture(scope="module")
def log() -> Log:
    return _log()


def _valid(ws: Any, lag: int, d: int, l_max: int = 3) -> tuple[Any, Any]:
    """Mean and covariance of the rows t-lag .. t+lag-1 of z(t), the ones valid at lag.

    (The other rows of a window valid only at a smaller lag belong to padding or to
    another episode, and are never used by the search.)
    """
    idx = np.arange((l_max - lag) * d, (l_max + lag) * d)
    return ws.mean[idx], ws.cov[np.ix_(idx, idx)]


def _close(got: Any, want: Any, lag: int, d: int) -> None:
    (gm, gc), (wm, wc) = _valid(got, lag, d), _valid(want, lag, d)
    np.testing.assert_allclose(gm, wm, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(gc, wc, rtol=1e-9, atol=1e-12 * np.abs(wc).max())


def _same(got: Any, want: Any) -> None:
    assert (got.l, got.n, got.n_samples, got.skipped_windows) == (
        want.l,
        want.n,
        want.n_samples,
        want.skipped_windows,
    )
    np.testing.assert_allclose(got.log_det_R, want.log_det_R, **REL)
    np.testing.assert_allclose(got.canonical_correlations, want.canonical_correlations, **REL)
    np.testing.assert_allclose(got.noise_covariance, want.noise_covariance, **REL)
    for g, w in zip(got.search, want.search, strict=True):
        assert (g.l, g.n, g.n_windows) == (w.l, w.n, w.n_windows)
        np.testing.assert_allclose([g.log_det_R, g.aic], [w.log_det_R, w.aic], **REL)


def test_every_episode_once_is_the_full_fit(log: Log) -> None:
    ep = accumulate_episodes(log_chunks(log, chunk_rows=333), options=OPTS)
    assert ep.episodes.tolist() == [0, 1, 2, 3, 4]
    full = accumulate_agents(log_chunks(log), None, None, 3, 3)
    total = ep.total()
    for a in ("obj", "two"):
        got, want = total.stats[a], full.stats[a]
        d = got.d
        for lag in range(1, 4):  # every window set of the chain, exactly the same windows
            assert got.n_windows(lag, lag) == want.n_windows(lag, lag)
            assert got.n_episode_windows(lag, lag) == want.n_episode_windows(lag, lag)
            _close(got.window_set(lag, lag), want.window_set(lag, lag), lag, d)
    want_fit = identify_log(log, options=OPTS)
    for a, got_fit in search_agents(total, OPTS).items():
        _same(got_fit, want_fit[a])


def test_merging_is_exact_and_associative(log: Log) -> None:
    t = log.table
    parts = [
        Log(t[t["episode"].isin(ids)].reset_index(drop=True), log.metadata)
        for ids in ([0, 1], [2], [3, 4])
    ]
    a, b, c = (accumulate_episodes(log_chunks(p), options=OPTS) for p in parts)
    left, right = a.merge(b).merge(c), a.merge(b.merge(c))
    whole = accumulate_episodes(log_chunks(log), options=OPTS)
    assert left.episodes.tolist() == right.episodes.tolist() == [0, 1, 2, 3, 4]
    for x in (left, right):
        for agent in ("obj", "two"):
            # The parts have other shifts (their own first rows): merged, they agree to rounding.
            np.testing.assert_array_equal(x.agents[agent].counts, whole.agents[agent].counts)
            for lag in (1, 2, 3):
                _close(
                    x.total().stats[agent].window_set(lag, lag),
                    whole.total().stats[agent].window_set(lag, lag),
                    lag,
                    x.agents[agent].m + x.agents[agent].q,
                )
    # The same episode id in two parts is one resampling unit: its sums add up.
    twice = a.merge(a)
    assert twice.episodes.tolist() == [0, 1]
    np.testing.assert_array_equal(twice.agents["obj"].counts, 2 * a.agents["obj"].counts)


def test_a_replicate_equals_the_refit_of_its_concatenated_episodes(log: Log) -> None:
    ep = accumulate_episodes(log_chunks(log), options=OPTS)
    weights = np.array([2, 0, 1, 0, 2])
    got = search_agents(ep.total(weights), OPTS)
    # The resampled log: episode e taken w[e] times, each copy its own episode.
    t = log.table
    copies, new_id = [], 0
    for e, w in zip(ep.episodes.tolist(), weights.tolist(), strict=True):
        for _ in range(w):
            copies.append(t[t["episode"] == e].assign(episode=new_id))
            new_id += 1
    resampled = Log(pd.concat(copies, ignore_index=True), log.metadata)
    want = identify_log(resampled, options=OPTS)
    for a in ("obj", "two"):
        _same(got[a], want[a])


def test_weights_are_checked(log: Log) -> None:
    ep = accumulate_episodes(log_chunks(log), options=OPTS)
    for bad in (np.ones(4, int), np.full(5, 0.5), np.array([1, 1, -1, 1, 1])):
        with pytest.raises(OptionError):
            ep.total(bad)


def test_resampling_is_multinomial_seeded_and_reproducible(log: Log) -> None:
    w, seq = resample_weights(5, 2000, 7)
    assert w.shape == (2000, 5) and (w.sum(axis=1) == 5).all()
    # Each episode is drawn Binomial(5, 1/5) times: mean 1, variance 4/5.
    np.testing.assert_allclose(w.mean(axis=0), 1.0, atol=0.07)
    np.testing.assert_allclose(w.var(axis=0), 0.8, atol=0.1)
    np.testing.assert_array_equal(w, resample_weights(5, 2000, 7)[0])
    assert not np.array_equal(w, resample_weights(5, 2000, 8)[0])
    ep = accumulate_episodes(log_chunks(log), options=OPTS)
    first = bootstrap(ep, OPTS, replicates=12, seed=np.random.SeedSequence(3, spawn_key=(1,)))
    again = bootstrap(
        ep,
        OPTS,
        replicates=12,
        seed=np.random.SeedSequence(first.entropy, spawn_key=first.spawn_key),
    )
    np.testing.assert_array_equal(first.weights, again.weights)
    assert [f and (f.l, f.n, f.log_det_R) for f in first.agents["obj"].fits] == [
        f and (f.l, f.n, f.log_det_R) for f in again.agents["obj"].fits
    ]
    fresh = bootstrap(ep, OPTS, replicates=3)  # no seed: fresh entropy, kept
    assert fresh.entropy > 0 and fresh.spawn_key == ()
    with pytest.raises(OptionError):
        resample_weights(1, 10, 0)
    with pytest.raises(OptionError):
        resample_weights(5, 0, 0)
    with pytest.raises(OptionError):
        resample_weights(5, 10, -1)


def test_each_replicate_is_the_search_on_its_resample(log: Log) -> None:
    ep = accumulate_episodes(log_chunks(log), options=OPTS)
    boot = bootstrap(ep, OPTS, replicates=6, seed=11)
    for row, fit in zip(boot.weights, boot.agents["two"].fits, strict=True):
        want = search_agents(ep.total(row), OPTS)["two"]
        assert isinstance(want, Identification)
        assert fit is not None and (fit.l, fit.n, fit.q) == (want.l, want.n, 1)
        assert fit.log_det_R == want.log_det_R


def _fit(l: int, n: int, q: int = 4, db: float = 20.0) -> ReplicateFit:
    return ReplicateFit(l, n, q, 0.0, np.full(q, 100.0), np.full(q, 100.0 / 10 ** (db / 10)))


def test_summary_counts_classes_and_spread() -> None:
    fits = [_fit(1, 3), _fit(1, 3), _fit(2, 8), _fit(3, 6, db=5.0), None]
    boot = AgentBootstrap("agent", tuple(fits), (None, None, None, None, "too few windows"))
    sm = summarize_bootstrap(boot, DEFAULT_PROTOTYPES, mover_threshold_db=10.0)
    want = [
        classify_point(n / 4, lag)[0].agent_class for lag, n in ((1, 3), (1, 3), (2, 8), (3, 6))
    ]
    assert want == ["stationary", "stationary", "passive", "active"]
    assert sm.shares == {"stationary": 0.4, "passive": 0.2, "active": 0.2}
    assert sm.failed == 1 and sm.replicates == 5
    assert sm.mover_shares == {"predictable": 0.0, "unpredictable": 0.2}
    ls, ns = np.array([1, 1, 2, 3]), np.array([3, 3, 8, 6])
    assert (sm.l_mean, sm.n_mean) == (ls.mean(), ns.mean())
    np.testing.assert_allclose([sm.l_sd, sm.n_sd], [ls.std(ddof=1), ns.std(ddof=1)])
    assert sm.l_range == (1, 3) and sm.n_range == (3, 8)
    assert sm.mode == (1, 3) and sm.mode_share == 0.4
    assert sm.points[0] == (0.75, 1.0, 2)
    np.testing.assert_allclose(sm.cov, np.cov(np.vstack([ns / 4, ls])))
    np.testing.assert_allclose([sm.predictability_mean], [(20 * 3 + 5) / 4])
    fields = sm.fields()
    assert fields["bootstrap.share.stationary"] == 0.4 and fields["bootstrap.mode"] == "1,3"
    none = summarize_bootstrap(AgentBootstrap("x", (None,), ("bad",)))
    assert none.failed == 1 and none.mode is None and none.points == ()


def test_plot_draws_one_cloud_per_agent(tmp_path: Path) -> None:
    fits = (_fit(1, 3), _fit(1, 3), _fit(2, 8), _fit(3, 6))
    sm = summarize_bootstrap(AgentBootstrap("agent", fits, (None,) * 4))
    flat = summarize_bootstrap(AgentBootstrap("ball", (_fit(2, 8, q=2),) * 3, (None,) * 3))
    rows = [
        {"agent": "agent", "n_over_p": 0.75, "l": 1, "class": "stationary"},
        {"agent": "ball", "n_over_p": 4.0, "l": 2, "class": "passive"},
    ]
    data = plot_classification(rows, tmp_path / "c.svg", clouds=[("agent", sm), ("ball", flat)])
    agent, ball = data.clouds
    assert [(x, y) for x, y, _ in agent.points] == [(0.75, 1.0), (1.5, 3.0), (2.0, 2.0)]
    assert [s for _, _, s in agent.points] == [0.5, 0.25, 0.25]
    assert agent.ellipse is not None and ball.ellipse is None  # the ball's cloud is one point
    x, y, w, h, _ = agent.ellipse
    assert (x, y) == (sm.n_over_p_mean, sm.l_mean)
    # One standard deviation: the axes are twice the square roots of the covariance's eigenvalues.
    np.testing.assert_allclose(sorted([w, h]), sorted(2 * np.sqrt(np.linalg.eigvalsh(sm.cov))))
    assert data.xlim[1] >= 4.0
    svg = (tmp_path / "c.svg").read_text()
    assert svg.count('id="bootstrap-ellipse') == 1 and "agent (bootstrap)" in svg


runner = CliRunner()


@pytest.fixture(scope="module")
def log_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("boot") / "log.parquet"
    io.write_log(_log(1), path)
    return path


def test_cli_bootstrap_rows_and_seed(log_file: Path, tmp_path: Path) -> None:
    args = ["classify", str(log_file), "--bootstrap", "15", "--l-max", "3", "--json"]
    first = runner.invoke(app, [*args, "--plot-file", str(tmp_path / "p.png")])
    assert first.exit_code == 0, first.output
    rows = [json.loads(x) for x in first.stdout.splitlines()]
    assert [r["agent"] for r in rows] == ["obj", "two"]
    for r in rows:
        shares = [r[f"bootstrap.share.{c}"] for c in ("stationary", "passive", "active")]
        assert abs(sum(shares) + r["bootstrap.failed"] / 15 - 1) < 1e-12
        assert r["bootstrap.replicates"] == 15 and r["bootstrap.episodes"] == 5
        assert r["bootstrap.seed_entropy"] == 0 and r["bootstrap.seed_spawn_key"] == "0"
    assert (tmp_path / "p.png").stat().st_size > 0
    again = runner.invoke(app, args)
    assert again.stdout == first.stdout
    other = runner.invoke(app, [*args, "--seed", "5"])
    assert other.exit_code == 0 and other.stdout != first.stdout
    # The library with log 0's seed gives the same replicates.
    res = bootstrap_path(
        log_file,
        replicates=15,
        seed=np.random.SeedSequence(0, spawn_key=(0,)),
        options=SearchOptions(l_max=3),
    )
    sm = summarize_bootstrap(res.bootstrap.agents["obj"])
    assert rows[0]["bootstrap.l_mean"] == sm.l_mean
    table = runner.invoke(app, args[:-1])
    assert table.exit_code == 0 and "Bootstrap: 15 resamples of the episodes" in table.stdout


def test_cli_bootstrap_needs_logs_with_episodes(log_file: Path, tmp_path: Path) -> None:
    model = tmp_path / "m" / "obj.json"
    assert (
        runner.invoke(
            app, ["identify", str(log_file), "-o", str(model.parent), "--l-max", "3"]
        ).exit_code
        == 0
    )
    res = runner.invoke(app, ["classify", str(model), "--bootstrap", "5"])
    assert res.exit_code == 2 and "no episodes to resample" in res.output
    one = tmp_path / "one.parquet"
    io.write_log(_log(2, episodes=(7,), steps=900), one)
    res = runner.invoke(app, ["classify", str(one), "--bootstrap", "5", "--l-max", "3"])
    assert res.exit_code == 1
    assert f"cvatool: error: {one}: the bootstrap resamples episodes and the log has 1" in (
        res.stderr
    )
    assert "Traceback" not in res.output

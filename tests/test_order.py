"""The one-pass engine against the plain reference, known systems, invariances, errors."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
import reference_cva as ref

from cvatool import ident
from cvatool.errors import IdentificationError
from cvatool.ident import aic as ident_aic
from cvatool.ident import cva


def _gappy_log(seed: int, steps: int = 1500, noise: float = 2.0, q: int = 2):
    """Three episodes with NaN gaps in y and u, large output means."""
    rng = np.random.default_rng(seed)
    sim = ref.simulate(rng, 2, 2, q, steps, noise=noise, offset=100.0)
    u, y = sim["u"], sim["y"].copy()
    episode = np.repeat([3, 4, 9], [steps // 3, steps // 3, steps - 2 * (steps // 3)])
    y[100:103, 0] = np.nan
    y[700, 1] = np.inf
    u = u.copy()
    u[1200:1202, 1] = np.nan
    return u, y, episode


def _engine_rows(ident: ident.Identification) -> dict[tuple[int, int, str | None], ident.SearchRow]:
    return {(r.l, r.n, r.windows): r for r in ident.search}


@pytest.mark.parametrize(
    ("procedure", "l_rule", "windows", "future_inputs"),
    [
        ("paper", "smallest-sufficient", "paired", "project"),
        ("paper", "min-aic", "per-l", "project"),
        ("paper", "n-stable", "paired", "keep"),
        ("aic", "smallest-sufficient", "paired", "project"),
        ("aic", "smallest-sufficient", "per-l", "keep"),
    ],
)
def test_search_table_matches_plain_reference(procedure, l_rule, windows, future_inputs):
    u, y, ep = _gappy_log(1)
    opts = ident.SearchOptions(
        procedure=procedure, l_rule=l_rule, windows=windows, future_inputs=future_inputs, l_max=4
    )
    got = ident.identify(u, y, ep, opts)
    rows, (l_sel, n_sel) = ref.search(
        u,
        y,
        ep,
        procedure=procedure,
        l_rule=l_rule,
        windows=windows,
        project=future_inputs == "project",
        l_max=4,
    )
    mine = _engine_rows(got)
    assert {(l, n, f"valid@l={lw}") for l, n, lw, *_ in rows} == set(mine)
    for l, n, lw, logdet, aic, count in rows:
        r = mine[(l, n, f"valid@l={lw}")]
        assert r.n_windows == count
        assert r.log_det_R == pytest.approx(logdet, rel=1e-8, abs=1e-9)
        assert r.aic == pytest.approx(aic, rel=1e-8, abs=1e-7)
    assert (got.l, got.n) == (l_sel, n_sel)
    assert sum(r.selected for r in got.search) == 1
    sel = next(r for r in got.search if r.selected)
    assert (sel.l, sel.n, sel.windows) == (l_sel, n_sel, f"valid@l={l_sel}")
    wins = ref.valid_windows(ep, u, y, l_sel, l_sel)
    plain = ref.fit(u, y, wins, l_sel, l_sel, project=future_inputs == "project")
    np.testing.assert_allclose(
        got.canonical_correlations, plain.correlations, rtol=1e-8, atol=1e-10
    )


def test_threshold_stop_takes_smallest_n_below():
    u, y, ep = _gappy_log(2, noise=0.05)
    got = ident.identify(u, y, ep, ident.SearchOptions(l_max=3))
    rows, sel = ref.search(u, y, ep, l_max=3)
    assert (got.l, got.n) == sel
    below = [r.n for r in got.search if r.l == got.l and r.log_det_R < 0]
    assert got.n == min(below)


@pytest.mark.parametrize(("n", "m", "q"), [(1, 1, 1), (2, 1, 1), (3, 2, 2), (4, 1, 3), (5, 2, 3)])
def test_known_order_and_poles_recovered(n, m, q):
    rng = np.random.default_rng(10 + n)
    sim = ref.simulate(rng, n, m, q, 6000, noise=0.05)
    got = ident.identify(sim["u"], sim["y"], None, ident.SearchOptions(procedure="aic", l_max=4))
    assert got.n == n
    eig = np.sort_complex(np.linalg.eigvals(got.A))
    np.testing.assert_allclose(eig, sim["eig"], atol=0.03)


def test_rescaling_a_feature_shifts_log_det_by_two_log_s():
    u, y, ep = _gappy_log(3)
    opts = ident.SearchOptions(procedure="aic", windows="per-l", l_max=3)
    a = ident.identify(u, y, ep, opts)
    y2 = y.copy()
    s = 7.5
    y2[:, 1] *= s
    b = ident.identify(u, y2, ep, opts)
    ra, rb = _engine_rows(a), _engine_rows(b)
    assert set(ra) == set(rb)
    for key in ra:
        assert rb[key].log_det_R - ra[key].log_det_R == pytest.approx(2 * np.log(s), abs=1e-8)
    np.testing.assert_allclose(a.canonical_correlations, b.canonical_correlations, atol=1e-10)
    for l in (1, 2, 3):
        best_a = min((r for r in a.search if r.l == l), key=lambda r: r.aic).n
        best_b = min((r for r in b.search if r.l == l), key=lambda r: r.aic).n
        assert best_a == best_b


def test_splitting_an_episode_equals_dropping_the_crossing_windows():
    u, y, ep = _gappy_log(4)
    split = ep.copy()
    split[300:500] = 99  # episode 3 becomes two
    big_l, big_k = 3, 3
    whole = cva.accumulate([(ep, u, y)], big_l, big_k)
    parts = cva.accumulate([(split, u, y)], big_l, big_k)
    layout = cva.Layout(big_l, 2, 2)
    for l in (1, 2, 3):
        # a window at t uses rows t-l .. t+l-1: it crosses the split when it holds 299 and 300
        ts = [t for t in ref.valid_windows(ep, u, y, l, l) if not 300 - l < t < 300 + l]
        assert ts == ref.valid_windows(split, u, y, l, l)
        plain = ref.fit(u, y, ts, l, l)
        fit = cva.canonical_fit(parts.window_set(l, l), layout, l, l)
        np.testing.assert_allclose(fit.correlations, plain.correlations, rtol=1e-8, atol=1e-10)
        assert parts.n_windows(l, l) == whole.n_windows(l, l) - (2 * l - 1)
        assert parts.n_windows(l, l) == len(ts)


def test_fixed_l_and_n():
    u, y, ep = _gappy_log(5)
    got = ident.identify(u, y, ep, ident.SearchOptions(l=2, n=3))
    assert (got.l, got.k, got.n) == (2, 2, 3)
    assert {r.l for r in got.search} == {2}
    got = ident.identify(u, y, ep, ident.SearchOptions(l=2, k=3))
    assert got.k == 3


def test_degenerate_constant_feature():
    u, y, ep = _gappy_log(6)
    y[:, 1] = 42.0
    with pytest.raises(IdentificationError, match=r"feature y\.ball\.yc is constant"):
        ident.identify(u, y, ep, agent="ball", outputs=["y.ball.xc", "y.ball.yc"])


def test_degenerate_collinear_inputs():
    u, y, ep = _gappy_log(7)
    u[:, 1] = 2.0 * u[:, 0] + 1.0
    with pytest.raises(IdentificationError, match=r"inputs u\.v and u\.phi are collinear"):
        ident.identify(u, y, ep, inputs=["u.v", "u.phi"])


def test_degenerate_too_few_windows():
    rng = np.random.default_rng(8)
    sim = ref.simulate(rng, 2, 2, 2, 16, noise=1.0)
    u, y, ep = sim["u"], sim["y"], np.zeros(16, np.int64)
    with pytest.raises(
        IdentificationError,
        match=r"only \d+ usable windows, need at least \d+ "
        r"for l=1",
    ):
        ident.identify(u, y, ep)


def test_degenerate_never_observed():
    u, y, ep = _gappy_log(9)
    y[::2, 0] = np.nan
    with pytest.raises(IdentificationError, match="never observed in a complete window"):
        ident.identify(u, y, ep, agent="goal")


def test_l_limited_by_window_count_is_noted():
    u, y, ep = _gappy_log(11)
    y[np.arange(0, 1500, 7), 0] = np.nan  # clean runs of 6 rows: l + k <= 6
    got = ident.identify(u, y, ep, ident.SearchOptions(procedure="aic", l_max=4))
    assert got.l <= 3
    assert any("limited" in note for note in got.notes)


class _TableStub:
    """The paper's Table 2 (ball, m = q = 2) as search tables, for the step-2(b) rules."""

    AIC = {1: [1964, 675], 2: [1725, 209, 163, 138], 3: [1709, 174, 112, 64, 75, 87]}
    LOGDET = {
        1: [5.82, 1.91],
        2: [5.13, 0.518, 0.342, 0.232],
        3: [5.12, 0.414, 0.187, 5.08e-3, 3.98e-3, 2.00e-3],
    }

    def __init__(self, l_rule: Any) -> None:
        self.opts = ident.SearchOptions(l_rule=l_rule, l_max=3)

    def table(self, l: int, lw: int) -> list[ident.SearchRow]:
        return [
            ident.SearchRow(l, l, n + 1, self.LOGDET[l][n], float(a), 330, f"valid@l={lw}")
            for n, a in enumerate(self.AIC[l])
        ]

    def top(self, l: int) -> int:
        return ident_aic.n_range(l, l, 2, 2)


def test_step_2b_rules_on_table_2():
    from cvatool.ident.procedure import _paper

    # docs/notes.md, note 12: smallest-sufficient reproduces the paper's l = 2, n = 4 ...
    def paper(stub: _TableStub, lags: list[int]) -> tuple[int, int]:
        l, n, _ = _paper(stub, lags)  # type: ignore[arg-type]  # duck-typed engine
        return l, n

    assert paper(_TableStub("smallest-sufficient"), [1, 2, 3]) == (2, 4)
    # ... where the literal rule (docs/notes.md, note 5) goes on while the minimum AIC falls.
    assert paper(_TableStub("min-aic"), [1, 2, 3]) == (3, 4)
    assert paper(_TableStub("n-stable"), [1, 2, 3]) == (2, 4)
    # Table 1, goal: the first n with log|R| < 0 is n* = 2 (docs/notes.md, note 4).
    goal = _TableStub("smallest-sufficient")
    goal.LOGDET = {1: [3.37, -0.001, -2.30, -3.79, -4.17, -4.41]}
    goal.AIC = {1: [1859, 121, -1052, -1802, -1978, -2070]}
    assert paper(goal, [1]) == (1, 2)


def test_fixed_k_other_than_l_matches_reference():
    u, y, ep = _gappy_log(12)
    got = ident.identify(u, y, ep, ident.SearchOptions(procedure="aic", l=2, k=3, windows="per-l"))
    ts = ref.valid_windows(ep, u, y, 2, 3)
    plain = ref.fit(u, y, ts, 2, 3)
    assert got.n_samples == len(ts)
    for r in got.search:
        assert r.log_det_R == pytest.approx(plain.log_det_R[r.n], rel=1e-8, abs=1e-9)
    np.testing.assert_allclose(
        got.canonical_correlations, plain.correlations, rtol=1e-8, atol=1e-10
    )


def test_degenerate_collinear_features():
    u, y, ep = _gappy_log(13)
    y[:, 1] = 3.0 * y[:, 0] - 7.0
    with pytest.raises(
        IdentificationError,
        match=r"features y\.goal\.xl and y\.goal\.xr are "
        "collinear",
    ):
        ident.identify(u, y, ep, agent="goal", outputs=["y.goal.xl", "y.goal.xr"])


@pytest.mark.parametrize(
    ("key", "value"), [("procedure", "best"), ("windows", "all"), ("l_max", 0), ("n", -1)]
)
def test_bad_options_are_refused(key, value):
    with pytest.raises(ValueError, match=key):
        ident.SearchOptions(**{key: value})


@pytest.mark.parametrize("project", [True, False])
def test_canonical_correlations_of_every_table_match_reference(project):
    u, y, ep = _gappy_log(14)
    stats = cva.accumulate([(ep, u, y)], 3, 3)
    layout = cva.Layout(3, 2, 2)
    for lw in (1, 2, 3):
        ts = ref.valid_windows(ep, u, y, lw, lw)
        for l in range(1, lw + 1):
            got = cva.canonical_fit(stats.window_set(lw, lw), layout, l, l, project=project)
            plain = ref.fit(u, y, ts, l, l, project=project)
            assert got.windows.count == len(ts)
            np.testing.assert_allclose(got.correlations, plain.correlations, rtol=1e-8, atol=1e-10)
            rows, _ = ident_aic.log_det_table(got, list(plain.log_det_R), 2, 2)
            for n, logdet, aic in rows:
                assert logdet == pytest.approx(plain.log_det_R[n], rel=1e-8, abs=1e-9)
                assert aic == pytest.approx(plain.aic[n], rel=1e-8, abs=1e-7)

"""The reproduction of Tables 1-3: checks on hand-made models (fast), and the real run (slow)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from test_classify import make_model

from cvatool import io
from cvatool.cli.reproduce_cmd import to_markdown
from cvatool.reproduce import tables as rt


def fake_models(strategy: str, *, ball_l: int = 2, random_db: float = 10.0) -> dict[str, Any]:
    """Models shaped like the paper's: variance 1e4 and error variance set by the dB wanted."""

    def model(agent: str, n: int, p: int, l: int, db: float) -> Any:
        m = make_model(agent, n=n, p=p, l=l, r_diag=[1e4 / 10 ** (db / 10)] * p,
                       variance=[1e4] * p)
        m["search"] = [
            {"l": lag, "k": lag, "n": k, "log_det_R": float(3 - 2 * k), "aic": float(100 - 10 * k),
             "selected": (lag, k) == (l, n)}
            for lag in range(1, l + 1) for k in range(1, 2 * lag + 1)
        ]
        return io.model_from_dict(m, f"{agent}.json")

    moving = strategy != "stationary"
    return {
        "ball": model("ball", 4 if ball_l > 1 else 2, 2, ball_l, 25.0),
        "goal": model("goal", 2, 6, 1, 35.0),
        "line": model("line", 3, 4, 1, 35.0),
        "agent": model("agent", 6 if moving else 3, 4, 3 if moving else 1,
                       random_db if strategy == "random" else 35.0),
    }


def run_fake(tmp_path: Path | None = None, **kw: Any) -> rt.Reproduction:
    return rt.reproduce_tables(
        steps=100,
        simulate=lambda strategy, steps, seed, episodes: strategy,  # the "log" is the strategy name
        identify=lambda log: fake_models(log, **kw),
        plot_path=None if tmp_path is None else tmp_path / "space.svg",
    )


def test_paper_tables_follow_notes_4() -> None:
    # The paper's n* for the goal and the line: the first n with log|R| < 0 (docs/notes.md, note 4).
    for agent in ("line", "goal"):
        rows = [r for r in rt.PAPER_TABLE1 if r["agent"] == agent]
        first_negative = next(r["n"] for r in rows if r["log_det_R"] < 0)
        assert [r["n"] for r in rows if r["selected"]] == [first_negative]
    assert [(r["l"], r["n"]) for r in rt.PAPER_TABLE2 if r["selected"]] == [(2, 4)]
    assert [(r["l"], r["n"]) for r in rt.PAPER_TABLE3] == [(1, 3), (3, 6), (3, 6), (3, 6)]


def test_all_expectations_met_on_paper_like_models(tmp_path: Path) -> None:
    rep = run_fake(tmp_path)
    assert [e.met for e in rep.expectations] == [True] * 6, rep.expectations
    # random 10 dB against 35 dB: a 25 dB gap
    assert "gap 25.0 dB" in rep.expectations[4].detail
    assert [(r["strategy"], r["l"], r["n"], r["mover"]) for r in rep.table3] == [
        ("stationary", 1, 3, None),
        ("random", 3, 6, "unpredictable"),
        ("forward-left", 3, 6, "predictable"),
        ("forward-right", 3, 6, "predictable"),
    ]
    # Table 1: ours at l = 1 only (n = 1, 2), beside the paper's n = 1..4 (line), 1..6 (goal)
    t1 = rt.table1_beside_paper(rep)
    line = [r for r in t1 if r["agent"] == "line"]
    assert [r["n"] for r in line] == [1, 2, 3, 4]
    assert line[0]["log_det_R"] == 1.0 and line[0]["paper_log_det_R"] == 3.78
    assert line[2]["log_det_R"] is None and line[2]["paper_selected"] == "*"
    # Table 2: ours l = 1..2, paper l = 1..3
    t2 = rt.table2_beside_paper(rep)
    assert [(r["l"], r["n"]) for r in t2][:6] == [(1, 1), (1, 2), (2, 1), (2, 2), (2, 3), (2, 4)]
    assert [r["selected"] for r in t2 if r["l"] == 2] == ["", "", "", "*"]
    # The plot holds every agent of every log.
    assert rep.plot is not None and len(rep.plot.agents) == 16
    assert "opponent (random walk)" in [a.label for a in rep.plot.agents]
    md = to_markdown(rep)
    assert "| line | 1 | 1 | 1 | 90 |  | - | 3.78 | 1632 |  |" in md
    assert "- met: ball at l >= 2." in md


def test_unmet_expectations_say_why() -> None:
    rep = run_fake(ball_l=1, random_db=30.0)
    by_name = {e.name.split(" (")[0]: e for e in rep.expectations}
    ball = by_name["ball at l >= 2"]
    assert not ball.met
    assert ball.detail.startswith("ball (stationary log): l=1, n/p=1.00;")
    far = by_name["random walk far less predictable than forward-left/right"]
    assert not far.met
    assert far.detail == ("random 30.0 dB, forward-left 35.0 dB, forward-right 35.0 dB;"
                          " gap 5.0 dB")
    assert by_name["goal and line at l = 1"].met


def test_reasons_for_l_and_class() -> None:
    def row(strategy: str, agent: str, l: int, n_over_p: float, cls: str) -> dict[str, Any]:
        return {"strategy": strategy, "agent": agent, "l": l, "n_over_p": n_over_p,
                "class": cls, "prototype": "ball", "distance": 0.5, "predictability": None}

    rows = [row("stationary", "line", 2, 1.25, "passive"), row("stationary", "goal", 1, 0.5,
                                                                 "stationary")]
    line = {**make_model("line", n=5, p=4, l=2), "options": {"threshold": 0.0}, "search": [
        {"l": 1, "k": 1, "n": 1, "log_det_R": 21.5, "aic": 0.0},
        {"l": 1, "k": 1, "n": 4, "log_det_R": 4.47, "aic": 0.0},
        {"l": 2, "k": 2, "n": 5, "log_det_R": 3.23, "aic": 0.0, "selected": True}]}
    models = {("stationary", "line"): io.model_from_dict(line, "line.json")}
    checks = rt.check_expectations(rows, models)
    assert checks[0].detail.startswith(
        "line (stationary log): l=2, n/p=1.25 [at l=1 the smallest log|R| is 4.47 (n=4), "
        "not below the threshold 0];")
    assert "line (stationary log): passive (nearest: ball, d=0.50), paper stationary" in (
        checks[5].detail)


def test_missing_agent_is_reported() -> None:
    def identify(log: Any) -> dict[str, Any]:
        models: dict[str, Any] = fake_models(log)
        if log == "forward-left":
            models["agent"] = "never observed"
        return models

    rep = rt.reproduce_tables(steps=100, simulate=lambda s, n, seed, e: s, identify=identify)
    assert rep.failures == ["agent (forward-left log): never observed"]
    movers = rep.expectations[3]
    assert not movers.met and "forward-left: not identified" in movers.detail


def test_search_rows_keep_one_window_set_per_l() -> None:
    def row(lag: int, n: int, windows: str, selected: bool = False) -> dict[str, Any]:
        return {"l": lag, "k": lag, "n": n, "log_det_R": float(10 * lag + n), "aic": 0.0,
                "n_windows": 500 - 10 * int(windows[-1]), "windows": windows,
                "selected": selected}

    model = {**make_model("ball", n=2, p=2, l=2), "search": [
        row(1, 1, "valid@l=2"), row(1, 2, "valid@l=2"),
        row(2, 1, "valid@l=3"), row(2, 2, "valid@l=3"),
        row(2, 1, "valid@l=2"), row(2, 2, "valid@l=2", selected=True),
        row(3, 1, "valid@l=3"), row(3, 1, "valid@l=4"),
    ]}
    rows = rt._search_rows(io.model_from_dict(model, "ball.json"))
    # l = 1: only one set; l = 2: the selected row's set; l = 3: its own windows
    assert [(r["l"], r["n"], r["n_windows"], r["selected"]) for r in rows] == [
        (1, 1, 480, False), (1, 2, 480, False),
        (2, 1, 480, False), (2, 2, 480, True),
        (3, 1, 470, False),
    ]


def test_smoke_on_short_sim_logs(tmp_path: Path) -> None:
    """Real simulator and identification, two short logs: every part is produced."""
    rep = rt.reproduce_tables(steps=2000, episodes=1, strategies=("stationary", "random"),
                              plot_path=tmp_path / "space.png")
    # Every agent of both logs is either classified or listed as not identified.
    done = {(r["strategy"], r["agent"]) for r in rep.classification}
    for strategy in ("stationary", "random"):
        for agent in ("ball", "goal", "line", "agent"):
            assert (strategy, agent) in done or f"{agent} ({strategy} log): " in " ".join(
                rep.failures)
    assert [r["strategy"] for r in rep.table3] == [
        s for s in ("stationary", "random") if (s, "agent") in done]
    assert rep.table2 and all(r["agent"] == "ball" for r in rep.table2)
    assert len(rep.expectations) == 6
    # forward-left/right were not run: the expectations that need them say so
    movers = rep.expectations[3]
    assert not movers.met and "forward-left: not identified" in movers.detail
    assert (tmp_path / "space.png").exists()
    assert "**Table 3** (opponent)" in to_markdown(rep)


@pytest.mark.slow
def test_full_reproduction(tmp_path: Path) -> None:
    """The real run (10 000-step logs): it must complete and report every expectation."""
    rep = rt.reproduce_tables(plot_path=tmp_path / "space.png")
    assert len(rep.expectations) == 6
    assert (tmp_path / "space.png").exists()
    assert not rep.failures, rep.failures

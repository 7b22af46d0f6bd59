"""The reproduction of Tables 1-3: checks on hand-made models (fast), and the real run (slow)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from test_classify import make_model

from cvatool import io
from cvatool.cli.reproduce_cmd import to_markdown
from cvatool.reproduce import seeds as rs
from cvatool.reproduce import tables as rt


def fake_models(strategy: str, *, ball_l: int = 2, random_db: float = 10.0) -> dict[str, Any]:
    """Models shaped like the paper's: variance 1e4 and error variance set by the dB wanted."""

    def model(agent: str, n: int, p: int, l: int, db: float) -> Any:
        m = make_model(agent, n=n, p=p, l=l, r_diag=[1e4 / 10 ** (db / 10)] * p, variance=[1e4] * p)
        m["search"] = [
            {
                "l": lag,
                "k": lag,
                "n": k,
                "log_det_R": float(3 - 2 * k),
                "aic": float(100 - 10 * k),
                "selected": (lag, k) == (l, n),
            }
            for lag in range(1, l + 1)
            for k in range(1, 2 * lag + 1)
        ]
        return io.model_from_dict(m, f"{agent}.json")

    moving = strategy != "stationary"
    return {
        "ball": model("ball", 4 if ball_l > 1 else 2, 2, ball_l, 25.0),
        "goal": model("goal", 2, 6, 1, 35.0),
        "line": model("line", 3, 4, 1, 35.0),
        "agent": model(
            "agent",
            6 if moving else 3,
            4,
            3 if moving else 1,
            random_db if strategy == "random" else 35.0,
        ),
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


def test_all_checks_met_on_paper_like_models(tmp_path: Path) -> None:
    rep = run_fake(tmp_path)
    assert [e.met for e in rep.expectations] == [True] * 4, rep.expectations
    assert [e.name for e in rep.expectations] == list(rt.CHECKS)
    # random 10 dB against 35 dB: a 25 dB gap
    assert rep.expectations[3].detail.startswith("gap 25.0 dB")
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


def test_unmet_checks_say_why() -> None:
    rep = run_fake(ball_l=1, random_db=30.0)
    c1, c2, c3, c4 = rep.expectations
    assert c1.met and c3.met
    assert not c2.met
    assert c2.detail.startswith("ball/st (l=1, n=2, stationary); ball/rw (l=1, n=2,")
    assert not c4.met
    assert c4.detail == ("gap 5.0 dB (random 30.0, forward-left 35.0, forward-right 35.0 dB)")


def _row(
    strategy: str, agent: str, l: int, n: int, p: int, cls: str, db: float | None = 20.0
) -> dict[str, Any]:
    return {
        "strategy": strategy,
        "agent": agent,
        "l": l,
        "n": n,
        "n_over_p": n / p,
        "class": cls,
        "predictability": db,
    }


def _paper_rows() -> list[dict[str, Any]]:
    rows = []
    for s in rt.STRATEGIES:
        rows += [
            _row(s, "goal", 1, 2, 6, "stationary"),
            _row(s, "line", 1, 3, 4, "stationary"),
            _row(s, "ball", 2, 4, 2, "passive"),
        ]
        rows.append(
            _row(s, "agent", 1, 3, 4, "stationary")
            if s == "stationary"
            else _row(s, "agent", 3, 6, 4, "active", 10.0 if s == "random" else 20.0)
        )
    return rows


def test_checks_as_the_issue_states_them() -> None:
    assert [e.met for e in rt.check_expectations(_paper_rows())] == [True] * 4

    def change(strategy: str, agent: str, **kw: Any) -> list[bool]:
        rows = [
            ({**r, **kw} if (r["strategy"], r["agent"]) == (strategy, agent) else r)
            for r in _paper_rows()
        ]
        return [e.met for e in rt.check_expectations(rows)]

    # C1: every log's goal and line, and the stationary opponent, at l = 1 and stationary
    assert change("forward-right", "line", l=2) == [False, True, True, True]
    assert change("stationary", "agent", **{"class": "passive"}) == [False, True, True, True]
    # C2: the ball at l = 2 exactly (not 3) and passive, in every log
    assert change("random", "ball", l=3) == [True, False, True, True]
    # C3: l >= 3, n/p above the stationary opponent's, active
    assert change("forward-left", "agent", l=2) == [True, True, False, True]
    assert change("random", "agent", l=4, n=3, n_over_p=0.75) == [True, True, False, True]
    assert change("random", "agent", **{"class": "passive"}) == [True, True, False, True]
    # C4: 6 dB below both circlers; 5.9 dB is not enough
    assert change("random", "agent", predictability=14.1) == [True, True, True, False]
    assert change("random", "agent", predictability=14.0) == [True, True, True, True]
    assert change("forward-left", "agent", predictability=None)[3] is False


def test_a_missed_l_says_what_the_search_saw() -> None:
    rows = [r for r in _paper_rows() if (r["strategy"], r["agent"]) != ("random", "agent")]
    rows.append(_row("random", "agent", 2, 6, 4, "passive", 10.0))
    profiles: dict[tuple[str, str], list[dict[str, Any]]] = {
        ("random", "agent"): [
            {"l": 1, "lw": 2, "min_log_det_R": 6.64, "best_n": 4, "top": 4, "drop": 0.79},
            {"l": 2, "lw": 3, "min_log_det_R": 5.67, "best_n": 6, "top": 8, "drop": 0.04},
            {"l": 3, "lw": 3, "min_log_det_R": 5.59, "best_n": 6, "top": 12, "drop": None},
        ]
    }
    c3 = rt.check_expectations(rows, profiles)[2]
    assert not c3.met
    assert c3.detail == (
        "agent/rw (l=2, n=6, passive) [min log|R| l=1: 6.64 (-0.79), "
        "l=2: 5.67 (-0.04), l=3: 5.59; never below 0] "
        "(stationary opponent n/p 0.75)"
    )


def test_missing_agent_is_reported() -> None:
    def identify(log: Any) -> dict[str, Any]:
        models: dict[str, Any] = fake_models(log)
        if log == "forward-left":
            models["agent"] = "never observed"
        return models

    rep = rt.reproduce_tables(steps=100, simulate=lambda s, n, seed, e: s, identify=identify)
    assert rep.failures == ["agent (forward-left log): never observed"]
    movers = rep.expectations[2]
    assert not movers.met and "agent/fl: not identified" in movers.detail
    assert not rep.expectations[3].met


def test_seeds_are_counted_and_shown_beside_the_paper(tmp_path: Path) -> None:
    # Seed 1's random walk is only 5 dB below the circlers: C4 holds in 2 of 3 seeds.
    rep = rs.reproduce_seeds(
        (0, 1, 2),
        steps=100,
        plot_path=tmp_path / "seeds.svg",
        simulate=lambda strategy, steps, seed, episodes: (strategy, seed),
        identify=lambda log: fake_models(log[0], random_db=30.0 if log[1] == 1 else 10.0),
    )
    assert rep.counts == [(name, met, 3) for name, met in zip(rt.CHECKS, (3, 3, 3, 2), strict=True)]
    assert rep.passed == [True, True, True, False]  # 2 of 3 is below 3 of 4
    assert [rs.needed(n) for n in (1, 2, 3, 4, 8)] == [1, 2, 3, 3, 6]
    t3 = rs.table3_seeds(rep)
    assert t3[1] == {
        "strategy": "random walk",
        "paper": "3,6",
        "seed 0": "3,6 a 10dB",
        "seed 1": "3,6 a 30dB",
        "seed 2": "3,6 a 10dB",
    }
    t2 = rs.table2_seeds(rep)
    assert t2[5] == {
        "l": 2,
        "n": 4,
        "paper": "0.232*",
        "seed 0": "-5.00*",
        "seed 1": "-5.00*",
        "seed 2": "-5.00*",
    }
    assert rs.table2_seeds(rep)[6]["seed 0"] is None  # our search stopped at l = 2
    assert rep.plot is not None and len(rep.plot.agents) == 48
    md = to_markdown(rep)
    assert "| C4 random walk >= 6 dB less predictable than both circlers | met | NOT | met |" in md
    assert "- seed 1, C4: gap 5.0 dB" in md


def test_search_rows_keep_one_window_set_per_l() -> None:
    def row(lag: int, n: int, windows: str, selected: bool = False) -> dict[str, Any]:
        return {
            "l": lag,
            "k": lag,
            "n": n,
            "log_det_R": float(10 * lag + n),
            "aic": 0.0,
            "n_windows": 500 - 10 * int(windows[-1]),
            "windows": windows,
            "selected": selected,
        }

    model = {
        **make_model("ball", n=2, p=2, l=2),
        "search": [
            row(1, 1, "valid@l=2"),
            row(1, 2, "valid@l=2"),
            row(2, 1, "valid@l=3"),
            row(2, 2, "valid@l=3"),
            row(2, 1, "valid@l=2"),
            row(2, 2, "valid@l=2", selected=True),
            row(3, 1, "valid@l=3"),
            row(3, 1, "valid@l=4"),
        ],
    }
    rows = rt._search_rows(io.model_from_dict(model, "ball.json"))
    # l = 1: only one set; l = 2: the selected row's set; l = 3: its own windows
    assert [(r["l"], r["n"], r["n_windows"], r["selected"]) for r in rows] == [
        (1, 1, 480, False),
        (1, 2, 480, False),
        (2, 1, 480, False),
        (2, 2, 480, True),
        (3, 1, 470, False),
    ]


def test_smoke_on_short_sim_logs(tmp_path: Path) -> None:
    """Real simulator and identification, two short logs: every part is produced."""
    rep = rt.reproduce_tables(
        steps=2000,
        episodes=1,
        strategies=("stationary", "random"),
        plot_path=tmp_path / "space.png",
    )
    # Every agent of both logs is either classified or listed as not identified.
    done = {(r["strategy"], r["agent"]) for r in rep.classification}
    for strategy in ("stationary", "random"):
        for agent in ("ball", "goal", "line", "agent"):
            assert (strategy, agent) in done or f"{agent} ({strategy} log): " in " ".join(
                rep.failures
            )
    assert [r["strategy"] for r in rep.table3] == [
        s for s in ("stationary", "random") if (s, "agent") in done
    ]
    assert rep.table3, "no opponent was identified in either log"  # else the line above is []==[]
    by_strategy = {r["strategy"]: r for r in rep.classification if r["agent"] == "agent"}
    for row in rep.table3:  # Table 3 shows the opponent's own model of that log
        assert (row["l"], row["n"]) == (
            by_strategy[row["strategy"]]["l"],
            by_strategy[row["strategy"]]["n"],
        )
    assert rep.table2 and all(r["agent"] == "ball" for r in rep.table2)
    assert len(rep.expectations) == 4
    # forward-left/right were not run: the checks that need them say so
    movers = rep.expectations[2]
    assert not movers.met and "agent/fl: not identified" in movers.detail
    assert (tmp_path / "space.png").exists()
    # The default identification gives the checks the search's profile.
    assert rep.profiles[("random", "agent")][0]["l"] == 1


@pytest.mark.slow
def test_full_reproduction(tmp_path: Path) -> None:
    """The real run (10 000-step logs): it must complete and report every expectation."""
    rep = rs.reproduce_seeds(plot_path=tmp_path / "space.png")
    assert len(rep.counts) == 4 and rep.seeds == (0, 1, 2, 3)
    assert (tmp_path / "space.png").exists()
    assert not any(run.failures for run in rep.runs)


def test_seeds_option() -> None:
    from typer.testing import CliRunner

    from cvatool.cli import app
    from cvatool.cli.reproduce_cmd import _parse_seeds

    assert _parse_seeds("0-2,5") == [0, 1, 2, 5] and _parse_seeds("7") == [7]
    for bad in ("x", "1,,2", "-1"):
        res = CliRunner().invoke(app, ["reproduce", "tables", "--seeds", bad])
        assert res.exit_code == 2 and "--seeds" in res.output, (bad, res.output)

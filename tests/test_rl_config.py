"""LearnConfig: the one place of the learner's defaults, validated; the CLI maps flags onto it."""

from __future__ import annotations

import dataclasses
from typing import Any

import pytest
import typer

from cvatool.cli import app
from cvatool.errors import OptionError
from cvatool.rl.config import LearnConfig
from cvatool.rl.learn import spawn_seeds


def test_default_is_the_tuned_configuration_and_paper_the_literal_reading() -> None:
    tuned, paper = LearnConfig(), LearnConfig.paper()
    assert (tuned.gamma, tuned.min_hold, tuned.refit) == (0.99, None, True)
    assert (tuned.min_hold_for("shoot"), tuned.min_hold_for("pass")) == (5, 1)
    assert tuned.use_current_frame and tuned.inputs_at_mean
    assert (paper.min_hold, paper.refit, paper.use_current_frame, paper.inputs_at_mean) == (
        1,
        False,
        False,
        False,
    )
    # Everything else is shared: only those four choices separate the two readings.
    differ = {
        f.name
        for f in dataclasses.fields(LearnConfig)
        if getattr(tuned, f.name) != getattr(paper, f.name)
    }
    # and the state's agents: the ball alone for shooting by default, every agent in the paper
    assert differ == {
        "min_hold",
        "refit",
        "use_current_frame",
        "inputs_at_mean",
        "default_agents",
        "dims",
        "support",  # offline only: None (per task) against the paper's 0
        "default_support",
        "plan_every",  # online: planning every 1000 episodes, not the paper's plain updates
    }
    assert (tuned.plan_every, paper.plan_every) == (1000, 0)
    assert tuned.dims_map == {"ball": 2, "agent": 3} and paper.dims == ()
    assert LearnConfig.paper(state="current").state == "current"


def test_the_state_agents_default_per_task_and_an_explicit_subset_wins() -> None:
    tuned, paper = LearnConfig(), LearnConfig.paper()
    assert tuned.agents_for("shoot") == ("ball",)
    assert tuned.agents_for("pass") == ("ball", "agent")
    assert paper.agents_for("shoot") is None and paper.agents_for("pass") is None
    assert LearnConfig(agents=("goal",)).agents_for("shoot") == ("goal",)
    assert LearnConfig(default_agents={"pass": ["ball"]}).agents_for("pass") == ("ball",)  # type: ignore[arg-type]
    assert LearnConfig(default_agents={"pass": ["ball"]}).agents_for("shoot") is None  # type: ignore[arg-type]


def test_the_min_hold_defaults_per_task_and_an_explicit_one_wins() -> None:
    tuned = LearnConfig()
    assert tuned.min_hold_for("explore") == 5  # a task without an entry
    assert LearnConfig(min_hold=3).min_hold_for("pass") == 3
    assert LearnConfig(max_hold=1).min_hold_for("shoot") == 1  # a default is cut to the cap
    assert LearnConfig.paper().min_hold_for("pass") == 1
    cfg = LearnConfig(default_min_hold={"pass": 4})  # type: ignore[arg-type]
    assert cfg.default_min_hold == (("pass", 4),) and cfg.min_hold_for("shoot") == 5
    assert cfg.to_dict()["default_min_hold"] == {"pass": 4}
    with pytest.raises(OptionError):
        LearnConfig(default_min_hold={"pass": 0})  # type: ignore[arg-type]


def test_frozen_and_normalized() -> None:
    cfg = LearnConfig(dims={"ball": 2}, bins=[-1, 1], agents=["ball"])  # type: ignore[arg-type]
    assert cfg.dims == (("ball", 2),) and cfg.bins == (-1.0, 1.0) and cfg.agents == ("ball",)
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.gamma = 0.5  # type: ignore[misc]


@pytest.mark.parametrize(
    ("change", "name"),
    [
        ({"gamma": 0.0}, "gamma"),
        ({"gamma": 1.5}, "gamma"),
        ({"state": "pixels"}, "state"),
        ({"min_hold": 60}, "min_hold"),
        ({"min_hold": 0}, "min_hold"),
        ({"default_min_hold": {"pass": 0}}, "default_min_hold"),
        ({"bins": (1.0, 1.0)}, "bins"),
        ({"bins": ()}, "bins"),
        ({"fallback": "guess"}, "fallback"),
        ({"episodes": 0}, "episodes"),
        ({"alpha": 0.0}, "alpha"),
        ({"dims": {"ball": 0}}, "dims"),
        ({"epsilon_end": 2.0}, "epsilon_end"),
    ],
)
def test_bad_values_are_option_errors_naming_the_field(change: dict[str, Any], name: str) -> None:
    with pytest.raises(OptionError) as info:
        LearnConfig(**change)
    assert info.value.name == name


def test_the_cli_defaults_are_the_librarys() -> None:
    command = typer.main.get_command(app).commands["learn"]  # type: ignore[attr-defined]
    flags = {p.name: p.default for p in command.params}
    cfg = LearnConfig()
    for name in (
        "episodes",
        "num_envs",
        "gamma",
        "max_hold",
        "min_hold",
        "tol",
        "alpha",
        "alpha_power",
        "alpha_floor",
        "epsilon_end",
        "refit",
        "fallback",
        "state",
        "remember_lost",
        "inputs_at_mean",
    ):
        assert flags[name] == getattr(cfg, name), name
    assert flags["current_frame"] == cfg.use_current_frame
    assert flags["dims"] is None and cfg.dims == (("ball", 2), ("agent", 3))  # the library's


def test_spawned_seeds_are_reproducible_and_independent() -> None:
    a = spawn_seeds(7, ["env", "explore"])
    assert a == spawn_seeds(7, ["env", "explore"])
    assert a["env"] != a["explore"] and a != spawn_seeds(8, ["env", "explore"])
    assert all(0 <= v < 2**63 for v in a.values())

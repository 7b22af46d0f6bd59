"""Reproduction of the paper's Table 4 (success rates of shooting and passing).

:func:`reproduce_learning` simulates explore logs, identifies the task's
agents with :func:`cvatool.ident.agents.identify_log` (or takes a models folder),
learns online with the ``current`` and the ``cva`` state, evaluates each
greedy policy, and puts the simulator's random and scripted baselines and the
paper's numbers beside ours.
"""

from __future__ import annotations

import tempfile
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from ..errors import LogError, OptionError
from ..rl.config import LearnConfig
from ..rl.evaluate import Evaluation, evaluate_named_policy
from ..rl.learn import learn_online, make_encoder
from ..rl.qtable import write_qtable
from ..rl.task_models import TASK_AGENTS
from .paper import PAPER_TABLE4

EXPLORE_OPPONENT = {"shoot": "none", "pass": "chaser"}
"""Opponent of the explore log whose identification gives each task's models."""


def identify_models(task: str, folder: Path, *, steps: int = 10_000, episodes: int = 4,
                    seed: int = 0, settings_overrides: Sequence[str] = ()) -> Path:
    """Simulate an explore log and write the task's agents' models to ``folder``.

    The default pipeline: ``cvatool sim --task explore`` (the identification
    gait unless ``settings_overrides`` say otherwise), then ``cvatool identify``.
    """
    from .. import sim
    from ..errors import IdentificationError
    from ..jobs.pipeline import identify_path

    log = sim.run(task="explore", opponent=EXPLORE_OPPONENT[task], episodes=episodes,
                  steps=steps, seed=seed,
                  settings=sim.Settings().with_overrides(list(settings_overrides)))
    log = replace(log, source=f"sim explore seed {seed}")
    result = identify_path(log, agents=list(TASK_AGENTS[task]), out_dir=folder)
    for res in result.agents:
        if res.model is None:
            raise IdentificationError(res.agent, str(res.problem))
    return folder


@dataclass(frozen=True)
class Setup:
    """One learning configuration of the reproduction: a label and a LearnConfig."""

    label: str
    config: LearnConfig


DEFAULT_SETUPS: dict[str, tuple[Setup, ...]] = {
    "shoot": (
        Setup("current (ball, goal, line)", LearnConfig.paper(state="current")),
        Setup("cva (ball, goal, line; paper's mu(t))", LearnConfig.paper(state="cva")),
        Setup("current (ball), tuned", LearnConfig(state="current", agents=("ball",))),
        Setup("cva (ball, 2 states), tuned",
              LearnConfig(state="cva", agents=("ball",), dims=(("ball", 2),))),
    ),
    "pass": (
        Setup("current (ball, agent)", LearnConfig.paper(state="current")),
        Setup("cva (ball, agent; paper's mu(t))", LearnConfig.paper(state="cva")),
        Setup("current (ball, agent), tuned", LearnConfig(state="current")),
        Setup("cva (ball 2, agent 2 states), tuned",
              LearnConfig(state="cva", dims=(("ball", 2), ("agent", 2)))),
    ),
}
"""What ``reproduce learning`` runs: the paper's reading of each state
(``LearnConfig.paper()``), and the variant that worked best here (the default
``LearnConfig()``: newest frame, inputs at their mean, holds of at least 5
ticks, Q refitted to the fixed point of the experience; for CVA the first
canonical states only)."""


@dataclass
class LearningReport:
    """The reproduction's rows and settings."""

    rows: list[dict[str, Any]] = field(default_factory=list)
    settings: dict[str, Any] = field(default_factory=dict)


def reproduce_learning(
    *,
    tasks: Sequence[str] = ("shoot", "pass"),
    episodes: int = 20_000,
    eval_episodes: int = 1000,
    seed: int = 0,
    num_envs: int = LearnConfig().num_envs,
    models: dict[str, Path] | None = None,
    setups: dict[str, tuple[Setup, ...]] | None = None,
    explore_steps: int = 10_000,
    work_dir: Path | None = None,
    progress: Callable[[str], None] | None = None,
) -> LearningReport:
    """Train and evaluate every task x state, with the baselines and the paper's numbers.

    Parameters
    ----------
    tasks : sequence of str
    episodes : int
        Online learning episodes per configuration (replacing the setups').
    eval_episodes : int
        Evaluation episodes per policy (seed ``seed + 1000``, unseen in learning).
    seed : int
        Seed of identification (explore log), learning and evaluation.
    models : dict of task to Path, optional
        Model folders to use instead of identifying from a fresh explore log.
    setups : dict of task to Setups, optional
        What to learn (default :data:`DEFAULT_SETUPS`: ``current`` and ``cva``,
        each in the paper's reading and tuned).
    work_dir : Path, optional
        Where models and Q-tables go (a temporary folder by default).
    progress : callable, optional
        Called with a line of text before each step.

    Raises
    ------
    OptionError
        A task that is not one of the learning tasks.
    """
    unknown = [t for t in tasks if t not in TASK_AGENTS]
    if unknown:
        raise OptionError("tasks", unknown[0], tuple(TASK_AGENTS))
    say = progress or (lambda _msg: None)
    root = Path(work_dir) if work_dir is not None else Path(tempfile.mkdtemp(prefix="cvarl-"))
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise LogError(root, f"cannot create the folder: {err.strerror or err}") from err
    report = LearningReport(settings={
        "episodes": episodes, "eval_episodes": eval_episodes, "seed": seed,
        "eval_seed": seed + 1000, "num_envs": num_envs, "explore_steps": explore_steps,
        "work_dir": str(root)})
    for task in tasks:
        folder = (models or {}).get(task)
        if folder is None:
            say(f"{task}: identifying {', '.join(TASK_AGENTS[task])} from an explore log")
            folder = identify_models(task, root / f"models-{task}", steps=explore_steps,
                                     seed=seed)
        for name in ("random", "scripted"):
            say(f"{task}: evaluating the {name} baseline")
            ev, _ = evaluate_named_policy(name, task=task, episodes=eval_episodes,
                                          seed=seed + 1000)
            report.rows.append(_row(task, name, None, ev))
        for setup in (setups or DEFAULT_SETUPS)[task]:
            cfg = replace(setup.config, episodes=episodes, num_envs=num_envs)
            say(f"{task}: learning with state {cfg.state} ({episodes} episodes)")
            enc, ests = make_encoder(task, folder, cfg)
            res = learn_online(task, enc, ests, seed=seed, config=cfg)
            name = setup.label
            stem = "".join(ch if ch.isalnum() else "-" for ch in name).strip("-")
            path = root / f"q-{task}-{stem}.parquet"
            write_qtable(path, res.table, res.encoder, res.info)
            ev, _ = evaluate_named_policy(str(path), task=task, episodes=eval_episodes,
                                          seed=seed + 1000)
            row = _row(task, name, PAPER_TABLE4.get((task, cfg.state)), ev)
            row["state"] = cfg.state
            row["config"] = cfg.to_dict()
            row.update(states=res.table.n_states, agents=",".join(res.info["agents"]),
                       learn_seconds=round(res.seconds, 1), qtable=str(path))
            report.rows.append(row)
    return report


def _row(task: str, policy: str, paper: float | None, ev: Evaluation) -> dict[str, Any]:
    d = asdict(ev)
    return {"task": task, "policy": policy, "paper": paper, **d}

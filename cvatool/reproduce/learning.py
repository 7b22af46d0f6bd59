"""Reproduction of the paper's Table 4 (success rates of shooting and passing).

:func:`reproduce_learning` simulates explore logs, identifies the task's
agents with :func:`cvatool.ident.agents.identify_log` (or takes a models folder),
learns online with the ``current`` and the ``cva`` state (each in the
paper's reading and with the library's defaults), evaluates each greedy
policy, and puts the simulator's oracle (the task's ceiling), scripted and
random policies and the paper's numbers beside ours, for 4 seeds pooled.
"""

from __future__ import annotations

import tempfile
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from ..errors import LogError, OptionError
from ..rl.config import LearnConfig
from ..rl.evaluate import Evaluation, evaluate_named_policy, wilson_interval
from ..rl.learn import learn_online, make_encoder
from ..rl.qtable import write_qtable
from ..rl.task_models import TASK_AGENTS
from .paper import PAPER_TABLE4

EXPLORE_OPPONENT = {"shoot": "none", "pass": "chaser"}
"""Opponent of the explore log whose identification gives each task's models."""


def identify_models(
    task: str,
    folder: Path,
    *,
    steps: int = 10_000,
    episodes: int = 4,
    seed: int = 0,
    settings_overrides: Sequence[str] = (),
) -> Path:
    """Simulate an explore log and write the task's agents' models to ``folder``.

    The default pipeline: ``cvatool sim --task explore`` (the identification
    gait unless ``settings_overrides`` say otherwise), then ``cvatool identify``.
    """
    from .. import sim
    from ..errors import IdentificationError
    from ..jobs.pipeline import identify_path

    log = sim.run(
        task="explore",
        opponent=EXPLORE_OPPONENT[task],
        episodes=episodes,
        steps=steps,
        seed=seed,
        settings=sim.Settings().with_overrides(list(settings_overrides)),
    )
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
    task: (
        Setup("current position, our defaults", replace(LearnConfig(), state="current")),
        Setup("CVA, our defaults", LearnConfig()),
    )
    for task in ("shoot", "pass")
}
"""What ``reproduce learning`` runs per task: the CVA state with the library's
defaults (``LearnConfig()``, the best configuration measured,
docs/learning-experiments.md) and the current position with the same agents,
bins and rules."""

PAPER_SETUPS: dict[str, tuple[Setup, ...]] = {
    task: (
        Setup("current position, paper's reading", LearnConfig.paper(state="current")),
        Setup("CVA, paper's reading", LearnConfig.paper(state="cva")),
    )
    for task in ("shoot", "pass")
}
"""The paper's literal reading (``LearnConfig.paper()``) of both states, added by
``reproduce learning --paper-rows``."""

BASELINES = ("oracle", "scripted", "random")
"""The simulator's own policies evaluated beside the learners (the oracle: the ceiling)."""


@dataclass
class LearningReport:
    """The reproduction's rows (one per task, policy and seed), pooled rows and settings."""

    rows: list[dict[str, Any]] = field(default_factory=list)
    settings: dict[str, Any] = field(default_factory=dict)
    pooled: list[dict[str, Any]] = field(default_factory=list)


def reproduce_learning(
    *,
    tasks: Sequence[str] = ("shoot", "pass"),
    episodes: int | None = None,
    eval_episodes: int = 1000,
    seeds: Sequence[int] = (1, 2, 3, 4),
    seed: int | None = None,
    num_envs: int | None = None,
    models: dict[str, Path] | None = None,
    setups: dict[str, tuple[Setup, ...]] | None = None,
    explore_steps: int = 10_000,
    work_dir: Path | None = None,
    progress: Callable[[str], None] | None = None,
) -> LearningReport:
    """Train and evaluate every task x setup for each seed, with the baselines and the paper.

    Per seed ``s``: the models come from the default pipeline (an explore log of
    seed ``s`` at the identification gait, identified with the defaults), the
    learning seed is ``s`` and the evaluation seed ``s + 1000`` (unseen in
    learning).  :attr:`LearningReport.pooled` pools the seeds' evaluation
    episodes of each row, with the 95 % Wilson interval of the pooled rate
    and the range of the per-seed rates.

    Parameters
    ----------
    tasks : sequence of str
    episodes : int, optional
        Online learning episodes per configuration (default: each setup's own).
    eval_episodes : int
        Evaluation episodes per policy and seed.
    seeds : sequence of int
        The seeds (default 1-4: seed 0 was the screening seed of
        docs/learning-experiments.md); ``seed`` gives a single one.
    num_envs : int, optional
        Environments of the learning batch (default: each setup's own).
    models : dict of task to Path, optional
        Model folders to use (for every seed) instead of identifying.
    setups : dict of task to Setups, optional
        What to learn (default :data:`DEFAULT_SETUPS`).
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
    run_seeds = [seed] if seed is not None else list(seeds)
    root = Path(work_dir) if work_dir is not None else Path(tempfile.mkdtemp(prefix="cvarl-"))
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise LogError(root, f"cannot create the folder: {err.strerror or err}") from err
    report = LearningReport(
        settings={
            "episodes": episodes,
            "eval_episodes": eval_episodes,
            "seeds": run_seeds,
            "eval_seeds": [s + 1000 for s in run_seeds],
            "num_envs": num_envs,
            "explore_steps": explore_steps,
            "work_dir": str(root),
        }
    )
    for task in tasks:
        for s in run_seeds:
            folder = (models or {}).get(task)
            if folder is None:
                say(
                    f"{task}, seed {s}: identifying {', '.join(TASK_AGENTS[task])} "
                    "from an explore log"
                )
                folder = identify_models(
                    task, root / f"models-{task}-{s}", steps=explore_steps, seed=s
                )
            for name in BASELINES:
                say(f"{task}, seed {s}: evaluating the {name} policy")
                ev, _ = evaluate_named_policy(
                    name, task=task, episodes=eval_episodes, seed=s + 1000
                )
                report.rows.append(_row(task, name, None, ev, s))
            for setup in (setups or DEFAULT_SETUPS)[task]:
                cfg = setup.config
                if episodes is not None:
                    cfg = replace(cfg, episodes=episodes)
                if num_envs is not None:
                    cfg = replace(cfg, num_envs=num_envs)
                say(f"{task}, seed {s}: learning {setup.label} ({cfg.episodes} episodes)")
                enc, ests = make_encoder(task, folder, cfg)
                res = learn_online(task, enc, ests, seed=s, config=cfg)
                stem = "".join(ch if ch.isalnum() else "-" for ch in setup.label).strip("-")
                path = root / f"q-{task}-{stem}-{s}.parquet"
                write_qtable(path, res.table, res.encoder, res.info)
                ev, _ = evaluate_named_policy(
                    str(path), task=task, episodes=eval_episodes, seed=s + 1000
                )
                row = _row(task, setup.label, PAPER_TABLE4.get((task, cfg.state)), ev, s)
                row.update(
                    state=cfg.state,
                    config=cfg.to_dict(),
                    states=res.table.n_states,
                    agents=",".join(res.info["agents"]),
                    learn_seconds=round(res.seconds, 1),
                    qtable=str(path),
                )
                report.rows.append(row)
    report.pooled = pool_rows(report.rows)
    return report


def pool_rows(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per (task, policy): the seeds' episodes pooled, Wilson interval, per-seed range."""
    out: dict[tuple[str, str], dict[str, Any]] = {}
    for r in rows:
        key = (r["task"], r["policy"])
        p = out.setdefault(
            key,
            {
                "task": r["task"],
                "policy": r["policy"],
                "paper": r["paper"],
                "state": r.get("state"),
                "episodes": 0,
                "successes": 0,
                "rates": [],
                "seeds": [],
                "states": [],
            },
        )
        p["episodes"] += r["episodes"]
        p["successes"] += r["successes"]
        p["rates"].append(r["success_rate"])
        p["seeds"].append(r["seed"])
        if "states" in r:
            p["states"].append(r["states"])
    for p in out.values():
        lo, hi = wilson_interval(p["successes"], p["episodes"])
        p.update(
            success_rate=p["successes"] / max(p["episodes"], 1),
            ci_low=lo,
            ci_high=hi,
            seed_min=min(p["rates"]),
            seed_max=max(p["rates"]),
        )
    return list(out.values())


def _row(task: str, policy: str, paper: float | None, ev: Evaluation, seed: int) -> dict[str, Any]:
    d = asdict(ev)
    return {"task": task, "policy": policy, "paper": paper, "seed": seed, **d}

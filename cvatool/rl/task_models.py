"""The identified models a task's state is built from (paper, Table 4).

Each agent of a task has a model file ``<agent>.json`` (docs/contract.md, section 3,
written by ``cvatool identify -o``), read with the one model loader,
:func:`cvatool.io.read_model`, which checks its contract version.  The CVA
state uses each model's estimator (Eq. 5, :func:`cvatool.ident.model.past_states`);
the ``current`` state its output means and variances.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from ..errors import ModelError, OptionError
from ..ident.model import Model

TASK_AGENTS: dict[str, tuple[str, ...]] = {
    "shoot": ("ball", "goal", "line"),
    "pass": ("ball", "agent"),
}
"""The agents whose states make the learner's state, per task (paper, Table 4)."""


def task_agents(task: str, agents: Sequence[str] | None = None) -> tuple[str, ...]:
    """The agents of ``task`` (or the explicit subset ``agents`` of them)."""
    if task not in TASK_AGENTS:
        raise OptionError("task", task, tuple(TASK_AGENTS))
    if agents is None:
        return TASK_AGENTS[task]
    extra = [a for a in agents if a not in TASK_AGENTS[task]]
    if extra:
        raise OptionError(
            "agents",
            extra,
            TASK_AGENTS[task],
            f"agents {extra} are not in task {task!r} ({', '.join(TASK_AGENTS[task])})",
        )
    return tuple(agents)


def load_task_models(
    folder: str | Path, task: str, agents: Sequence[str] | None = None
) -> list[Model]:
    """Load ``<agent>.json`` from ``folder`` for each agent of ``task``, in task order.

    Raises
    ------
    ModelError
        A model is missing, unreadable, or is the model of another agent.
    """
    root = Path(folder)
    wanted = task_agents(task, agents)
    if not root.is_dir():
        raise ModelError(root, "models folder does not exist")
    found = sorted(p.stem for p in root.glob("*.json"))
    missing = [a for a in wanted if a not in found]
    if missing:
        raise ModelError(
            root,
            f"no model for {', '.join(missing)}: task {task!r} needs models of "
            f"{', '.join(wanted)}, found {', '.join(found) or 'none'}",
        )
    from ..io import read_model

    out = []
    for agent in wanted:
        model = read_model(root / f"{agent}.json")
        if model.agent != agent:
            raise ModelError(
                model.file, f"is the model of agent {model.agent!r}, expected {agent!r}"
            )
        bad = [c for c in model.outputs if not c.startswith(f"y.{agent}.")]
        if bad:
            raise ModelError(model.file, f"outputs {bad} are not columns of agent {agent!r}")
        out.append(model)
    inputs = {e.inputs for e in out}
    if len(inputs) > 1:
        raise ModelError(root, f"models disagree on the inputs: {sorted(inputs)}")
    return out

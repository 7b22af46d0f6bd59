"""The simulated soccer world of the paper: physics, camera, tasks, logs.

Public API::

    Settings                      one frozen dataclass tree, SI units, dotted --set keys
    ACTIONS                       (7, 2) int array of (v, phi); row index = action id
    SoccerEnv(task, opponent, settings, max_steps)          Gymnasium-shaped, one env
    VecSoccerEnv(num_envs, task=, opponent=, settings=, seed=, max_steps=)   batched
    run(task, opponent, episodes, steps, seed, settings, policy) -> Log
    scripted_policy, random_policy, HeldRandomPolicy, load_policy
    Renderer(settings).camera(snapshot) / .top(snapshot, trail)   pictures (numpy)
    Snapshot(learner, ball, agent)                        poses to draw; SoccerEnv.snapshot()

See :mod:`cvatool.sim.world` (physics), :mod:`cvatool.sim.camera` (features and
their NaN rules), :mod:`cvatool.sim.agents` (strategies),
:mod:`cvatool.sim.tasks` (rewards and episodes), :mod:`cvatool.sim.render`
(camera and top views) and :mod:`cvatool.sim.foxglove` (Foxglove messages).
"""

from __future__ import annotations

from .agents import STRATEGIES, HeldRandomPolicy, load_policy, random_policy, scripted_policy
from .camera import feature_names
from .env import SoccerEnv
from .render import Renderer, Snapshot
from .run import run
from .settings import InvalidActionError, Settings
from .tasks import TASKS
from .vec import VecSoccerEnv
from .world import ACTIONS, action_id

__all__ = [
    "ACTIONS",
    "STRATEGIES",
    "TASKS",
    "HeldRandomPolicy",
    "InvalidActionError",
    "Renderer",
    "Settings",
    "Snapshot",
    "SoccerEnv",
    "VecSoccerEnv",
    "action_id",
    "feature_names",
    "load_policy",
    "random_policy",
    "run",
    "scripted_policy",
]

"""The metadata keys of a simulated log, written by :func:`cvatool.sim.run`.

``convert`` (the Foxglove topics), ``learn`` and the Minari export read them
back; a log without :data:`SETTINGS_KEY` is not a simulator's.
"""

from __future__ import annotations

SETTINGS_KEY = "cvatool.sim.settings"
"""The world's settings, JSON (:meth:`cvatool.sim.Settings.to_json`)."""

TASK_KEY = "cvatool.sim.task"
"""The task (``explore``, ``shoot``, ``pass``)."""

OPPONENT_KEY = "cvatool.sim.opponent"
"""The other robot's strategy."""

POLICY_KEY = "cvatool.sim.policy"
"""The learner's policy, by name (``scripted``, ``oracle``, a Q-table's path...)."""

SEED_KEY = "cvatool.sim.seed"
"""The seed, or the empty string for none."""

UNITS_KEY = "cvatool.units"
"""The columns' units, JSON ``{column: unit}``."""

FINAL_OBS_KEY = "cvatool.sim.final_obs"
"""Each episode's observation after its last step (the log's rows hold the
observations before each command, so the last one is not a row): JSON
``{"columns": [...], "episodes": [[...], ...]}``, episodes in order, NaN as null.
Offline RL needs it (a Minari episode has one observation more than actions)."""

"""The observation after each episode's last step, kept in a simulated log's metadata.

A log row holds the observation seen before its command, so the observation
that follows an episode's last command is not a row; offline RL needs it (a
Minari episode has one observation more than actions), and the simulator has
it.  :func:`cvatool.sim.run` records it under :data:`FINAL_OBS_KEY`.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from .log_keys import FINAL_OBS_KEY

__all__ = ["FINAL_OBS_KEY", "final_observations", "final_observations_json"]


def final_observations_json(columns: Sequence[str], values: NDArray[np.float64]) -> str:
    """The :data:`FINAL_OBS_KEY` value for ``values`` (episodes x columns)."""
    rows = [[None if v != v else v for v in row] for row in values.tolist()]
    return json.dumps({"columns": list(columns), "episodes": rows})


def final_observations(metadata: Mapping[str, str]) -> tuple[list[str], NDArray[np.float64]] | None:
    """The columns and the (episodes x columns) final observations of a sim log, if recorded."""
    text = metadata.get(FINAL_OBS_KEY)
    if not text:
        return None
    doc = json.loads(text)
    values = np.array(
        [[np.nan if v is None else v for v in row] for row in doc["episodes"]], dtype=np.float64
    ).reshape(len(doc["episodes"]), len(doc["columns"]))
    return list(doc["columns"]), values

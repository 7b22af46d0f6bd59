"""Logs as Minari datasets (offline RL), and back: ``cvatool minari export|import``.

Minari (the Farama Foundation's format for offline reinforcement learning)
stores episodes of Gymnasium transitions: N + 1 observations, N actions,
rewards, terminations and truncations.  A log row holds the observation
``y(t)`` seen before the command ``u(t)``, the reward after it and ``done``
(docs/contract.md, section 1), so an episode of N rows gives N transitions
with:

- observations: the ``y.*`` columns (pixels, NaN = not observed), plus the
  observation after the last step, which a simulated log records in its
  metadata (:data:`cvatool.sim.run.FINAL_OBS_KEY`).  A log without it (a
  robot's) cannot give the last transition: its last row becomes the final
  observation, and that episode ends truncated there (reported);
- actions: the simulator's action ids (``Discrete(7)``) when the inputs are
  ``u.v`` and ``u.phi`` on its command grid, else the ``u.*`` values (a Box);
- terminations: ``done`` and not ``truncated``; truncations: ``truncated``
  (a log whose last episode has no ``done`` ends truncated);
- infos: ``timestamp`` and the ``truth.*`` columns, so that an import gives
  the log back.

A simulated log's dataset records the environment (``cvatool/Soccer-v0`` with
its task, opponent, settings and step limit, observations with NaN), so
``minari.load_dataset(id).recover_environment()`` builds the world that made
it.  Minari is the optional extra ``cvatool[minari]``.
"""

from __future__ import annotations

import json
import os
import warnings
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..contract import INPUT_RE, OUTPUT_RE, TRUTH_RE, Log
from ..errors import DependencyError, LogError, OptionError
from ._minari_episodes import action_ids, episode_buffer, episode_finals, episode_rows

ENV_ID = "cvatool/Soccer-v0"
ENTRY_POINT = "cvatool.rl.minari:soccer_env"
SIM_INPUTS = ["u.v", "u.phi"]
METADATA_KEY = "cvatool"
"""The dataset metadata key holding the column names and the logs' metadata."""


def _minari() -> Any:
    try:
        import minari
    except ImportError as err:
        raise DependencyError("minari", "cvatool[minari]") from err
    return minari


@contextmanager
def datasets_root(root: str | Path | None) -> Iterator[None]:
    """Use ``root`` as Minari's datasets folder (``MINARI_DATASETS_PATH``) in this block."""
    if root is None:
        yield
        return
    old = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(Path(root).resolve())
    try:
        yield
    finally:
        if old is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = old


def soccer_env(
    task: str = "shoot",
    opponent: str | None = None,
    settings: dict[str, Any] | None = None,
    max_steps: int | None = None,
    missing: float | None = None,
) -> Any:
    """The Gymnasium soccer env from JSON-able arguments (the entry point of exported specs)."""
    from ..sim.gym import GymSoccerEnv
    from ..sim.settings import Settings

    s = Settings.from_dict(settings) if settings else None
    return GymSoccerEnv(
        task=task, opponent=opponent, settings=s, max_steps=max_steps, missing=missing
    )


@dataclass
class ExportSummary:
    """What :func:`export_logs` wrote."""

    dataset_id: str
    episodes: int
    steps: int
    path: str
    cut_episodes: list[str] = field(default_factory=list)
    """Episodes without a final observation (their last row became it), as ``log#episode``."""


def _env_spec(log: Log, lengths: list[int], truncated: list[bool]) -> Any:
    """The EnvSpec of the simulated log's world (None for another log)."""
    meta = log.metadata
    from ..sim.log_keys import OPPONENT_KEY, SETTINGS_KEY, TASK_KEY

    if TASK_KEY not in meta:
        return None
    from gymnasium.envs.registration import EnvSpec

    settings = json.loads(meta[SETTINGS_KEY]) if SETTINGS_KEY in meta else {}
    cut = [n for n, t in zip(lengths, truncated, strict=True) if t]
    kwargs = {
        "task": meta[TASK_KEY],
        "opponent": meta.get(OPPONENT_KEY),
        "settings": settings,
        "max_steps": max(cut) if cut else None,
        "missing": None,
    }
    return EnvSpec(id=ENV_ID, entry_point=ENTRY_POINT, kwargs=kwargs)


def export_logs(
    logs: Sequence[str | Path],
    dataset_id: str,
    *,
    root: str | Path | None = None,
    author: str | None = None,
    author_email: str | None = None,
    code_permalink: str | None = None,
    description: str | None = None,
) -> ExportSummary:
    """Write the episodes of ``logs`` as the Minari dataset ``dataset_id`` (arrow format).

    Parameters
    ----------
    logs : sequence of path
        Logs with the same ``y.*`` and ``u.*`` columns (Parquet or MCAP).
    dataset_id : str
        ``NAMESPACE/NAME-vN`` (or ``NAME-vN``), Minari's naming.
    root : path, optional
        Minari's datasets folder (default ``MINARI_DATASETS_PATH``, else ``~/.minari``).
    author, author_email, code_permalink, description : str, optional
        The dataset's metadata (Minari's fields).

    Raises
    ------
    OptionError
        A malformed ``dataset_id``, or one that exists already.
    LogError
        A log that cannot be read, or whose columns differ from the first's.
    DependencyError
        Minari is not installed.
    """
    from .. import io
    from ..sim.log_keys import FINAL_OBS_KEY, POLICY_KEY

    minari = _minari()
    from gymnasium import spaces
    from minari.data_collector import EpisodeBuffer

    _check_id(dataset_id)
    buffers: list[Any] = []
    cut: list[str] = []
    first_meta: Log | None = None
    names: list[str] = []
    inputs: list[str] = []
    truth: list[str] = []
    discrete = True
    lengths: list[int] = []
    truncs: list[bool] = []
    for path in logs:
        log = io.read_log(path)
        cols = [str(c) for c in log.table.columns]
        y = [c for c in cols if OUTPUT_RE.match(c)]
        u = [c for c in cols if INPUT_RE.match(c)]
        if first_meta is None:
            names, inputs, first_meta = y, u, log
            truth = [c for c in cols if TRUTH_RE.match(c)]
            discrete = (
                inputs == SIM_INPUTS
                and action_ids(log.table[inputs].to_numpy(np.float64)) is not None
            )
        elif (y, u) != (names, inputs):
            raise LogError(
                path,
                f"its columns differ from {logs[0]}'s: a dataset has one "
                "observation and action space",
            )
        finals = episode_finals(log, names)
        for k, rows in enumerate(episode_rows(log)):
            buf, was_cut = episode_buffer(
                EpisodeBuffer,
                log,
                rows,
                names,
                inputs,
                truth,
                discrete,
                None if finals is None or k >= len(finals) else finals[k],
                len(buffers),
            )
            if buf is None:
                cut.append(f"{path}#{int(log.table['episode'].iloc[rows[0]])} (one row)")
                continue
            if was_cut:
                cut.append(f"{path}#{int(log.table['episode'].iloc[rows[0]])}")
            buffers.append(buf)
            lengths.append(len(buf.rewards))
            truncs.append(bool(buf.truncations[-1]))
    if not buffers:
        raise LogError(logs[0], "no episode of two rows or more to export")
    assert first_meta is not None
    spec = _env_spec(first_meta, lengths, truncs)
    obs_space = spaces.Box(-np.inf, np.inf, (len(names),), np.float64)
    if spec is not None:  # the world's own bounds (pixels, widened by the noise)
        own = soccer_env(**spec.kwargs).observation_space
        if own.shape == obs_space.shape:
            obs_space = spaces.Box(own.low, own.high, dtype=np.float64)
    act_space = (
        spaces.Discrete(7) if discrete else spaces.Box(-np.inf, np.inf, (len(inputs),), np.float64)
    )
    with datasets_root(root), warnings.catch_warnings():
        # Minari recommends the optional fields with warnings; they are options here
        warnings.filterwarnings("ignore", category=UserWarning, module="minari")
        if _exists(minari, dataset_id):
            raise OptionError(
                "dataset_id",
                dataset_id,
                "a new dataset id",
                f"dataset {dataset_id!r} exists already (delete it with "
                "minari.delete_dataset, or bump its version)",
            )
        dataset = minari.create_dataset_from_buffers(
            dataset_id,
            buffers,
            env=spec,
            observation_space=obs_space,
            action_space=act_space,
            author=author or "cvatool",
            author_email=author_email,
            code_permalink=code_permalink,
            algorithm_name=first_meta.metadata.get(POLICY_KEY, "logged behaviour"),
            description=description or f"cvatool logs: {', '.join(map(str, logs))}",
            data_format="arrow",
        )
        dataset.storage.update_metadata(
            {
                METADATA_KEY: {
                    "observation_columns": names,
                    "action_columns": inputs,
                    "actions": "sim action ids (cvatool.sim.ACTIONS)" if discrete else "inputs",
                    "truth_columns": truth,
                    "logs": [str(p) for p in logs],
                    "log_metadata": {
                        k: v for k, v in first_meta.metadata.items() if k != FINAL_OBS_KEY
                    },
                }
            }
        )
        path = str(dataset.storage.data_path.parent)
    return ExportSummary(dataset_id, len(buffers), int(sum(lengths)), path, cut)


def _exists(minari: Any, dataset_id: str) -> bool:
    return dataset_id in minari.list_local_datasets()


def _check_id(dataset_id: str) -> None:
    """Minari's own rule for dataset ids, as an OptionError."""
    from minari.dataset.minari_dataset import parse_dataset_id

    try:
        parse_dataset_id(dataset_id)
    except ValueError:
        raise OptionError("dataset_id", dataset_id, "NAMESPACE/NAME-vN (Minari's naming)") from None


def import_dataset(dataset_id: str, *, root: str | Path | None = None) -> Log:
    """Read the Minari dataset ``dataset_id`` back as one log (episodes in order).

    A dataset that cvatool exported gives its columns back (``y.*``, ``u.*``,
    ``reward``, ``done``, ``truncated``, ``timestamp``, ``truth.*``) and the
    final observations in the metadata; another dataset's observations become
    ``y.obs.o<i>`` and its actions ``u.a<i>`` (or ``u.action`` for a discrete one).

    Raises
    ------
    OptionError
        No such dataset in the datasets folder.
    DependencyError
        Minari is not installed.
    """
    import pandas as pd

    minari = _minari()
    from ..sim.final_obs import FINAL_OBS_KEY, final_observations_json
    from ..sim.world import ACTIONS

    with datasets_root(root):
        try:
            dataset = minari.load_dataset(dataset_id)
        except (FileNotFoundError, ValueError) as err:
            raise OptionError(
                "dataset_id",
                dataset_id,
                "a local Minari dataset",
                f"no local Minari dataset {dataset_id!r} ({err})",
            ) from None
        meta = dataset.storage.metadata.get(METADATA_KEY) or {}
        episodes = list(dataset.iterate_episodes())
    first = np.asarray(episodes[0].observations)
    names = meta.get("observation_columns") or [f"y.obs.o{i}" for i in range(first.shape[1])]
    inputs = meta.get("action_columns")
    discrete = meta.get("actions", "").startswith("sim action ids")
    frames, finals = [], []
    for k, ep in enumerate(episodes):
        obs = np.asarray(ep.observations, dtype=np.float64)
        act = np.asarray(ep.actions)
        n = len(act)
        cols: dict[str, Any] = {}
        infos = ep.infos or {}
        if "timestamp" in infos:
            cols["timestamp"] = np.asarray(infos["timestamp"], dtype=np.int64)[:n]
        cols["episode"] = np.full(n, k, dtype=np.int64)
        if discrete:
            u = ACTIONS[act.astype(np.int64)].astype(np.float64)
            cols.update({c: u[:, i] for i, c in enumerate(inputs or SIM_INPUTS)})
        elif act.ndim == 1:
            cols["u.action" if not inputs else inputs[0]] = act.astype(np.float64)
        else:
            for i in range(act.shape[1]):
                cols[inputs[i] if inputs else f"u.a{i}"] = act[:, i].astype(np.float64)
        for i, c in enumerate(names):
            cols[c] = obs[:n, i]
        cols["reward"] = np.asarray(ep.rewards, dtype=np.float64)
        term = np.asarray(ep.terminations, dtype=bool)
        trunc = np.asarray(ep.truncations, dtype=bool)
        cols["done"] = term | trunc
        cols["truncated"] = trunc
        for c in meta.get("truth_columns", []):
            if c in infos:
                cols[c] = np.asarray(infos[c], dtype=np.float64)[:n]
        frames.append(pd.DataFrame(cols))
        finals.append(obs[n])
    table = pd.concat(frames, ignore_index=True)
    metadata = {str(k): str(v) for k, v in (meta.get("log_metadata") or {}).items()}
    metadata[FINAL_OBS_KEY] = final_observations_json(names, np.vstack(finals))
    metadata["cvatool.minari.dataset_id"] = dataset_id
    return Log(table=table, metadata=metadata, source=f"minari:{dataset_id}")

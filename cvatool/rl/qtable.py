"""The Q-table file: Parquet rows (state columns, action, q, visits) plus metadata.

One row per *seen* state-action (``visits > 0``).  File metadata:

``cvatool.qtable``
    A JSON document described by ``cvatool/schemas/qtable.schema.json``: the state
    (kind, bins, and what rebuilds the encoder: the models' whole documents
    with their files' sha256 and the states kept, or the standardization),
    gamma, the learning-rate and
    exploration settings, ``max_hold``, seeds, task, agents, the fallback for
    unseen states, coverage, and the column list.
``cvatool.policy``
    For ``current`` states only: the observation column and pixel bin edges of
    each state column, the minimal form ``cvatool.sim.load_policy`` reads (so a
    table can drive the simulator's ``policy:PATH`` partner).
``cvatool.contract``
    ``"1"``.

Written atomically (temporary file, then rename).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..contract import CONTRACT_KEY, CONTRACT_VERSION
from ..errors import ModelError
from .qlearning import QTable
from .quantize import CODE_DTYPE, StateIndex
from .states import CurrentEncoder, StateEncoder, encoder_from_dict

QTABLE_KEY = "cvatool.qtable"
POLICY_KEY = "cvatool.policy"
FORMAT_VERSION = 2
"""2: a cva state holds whole model documents (1 held estimators only)."""


@dataclass(frozen=True)
class QTableFile:
    """A Q-table read back: the values, the state encoder and the metadata."""

    table: QTable
    encoder: StateEncoder
    metadata: dict[str, Any]


def _policy_spec(encoder: CurrentEncoder) -> dict[str, Any]:
    st = encoder.standardizer
    edges = [
        (st.mean_[j] + st.std_[j] * np.asarray(encoder.bins)).tolist()
        for j in range(len(encoder.obs_columns))
    ]
    return {"features": list(encoder.obs_columns), "edges": edges}


def build_metadata(encoder: StateEncoder, table: QTable, info: Mapping[str, Any]) -> dict[str, Any]:
    """The ``cvatool.qtable`` document: ``info`` (gamma, task, seeds, ...) plus the state."""
    cols = [{"name": c, "type": "int32"} for c in encoder.state_columns]
    cols += [
        {"name": "action", "type": "int32"},
        {"name": "q", "type": "float64"},
        {"name": "visits", "type": "int64"},
    ]
    meta: dict[str, Any] = {
        "format": "cvatool.qtable",
        "version": FORMAT_VERSION,
        "state_kind": encoder.kind,
        "state_columns": encoder.state_columns,
        "n_actions": table.n_actions,
        "columns": cols,
    }
    meta.update(dict(info))
    meta["state"] = encoder.to_dict()
    meta["bins"] = meta["state"].get("bins")
    return meta


def write_qtable(
    path: str | Path, table: QTable, encoder: StateEncoder, info: Mapping[str, Any]
) -> dict[str, Any]:
    """Write the seen rows of ``table`` with their metadata to ``path`` (atomically).

    Parameters
    ----------
    path : str or pathlib.Path
    table : QTable
    encoder : StateEncoder
        The state the table is indexed by (rebuilt from the file by :func:`read_qtable`).
    info : mapping
        Run facts for the metadata: ``gamma``, ``max_hold``, ``alpha``,
        ``task``, ``agents``, ``models`` (agent -> sha256), ``seeds``, ...

    Returns
    -------
    dict
        The metadata document written.
    """
    from .. import io as cio

    meta = build_metadata(encoder, table, info)
    rows = table.index.rows()
    n = rows.shape[0]
    seen = table.visits[:n] > 0
    s_idx, a_idx = np.nonzero(seen)
    arrays: dict[str, Any] = {}
    for j, name in enumerate(encoder.state_columns):
        arrays[name] = pa.array(rows[s_idx, j].astype(np.int32), pa.int32())
    arrays["action"] = pa.array(a_idx.astype(np.int32), pa.int32())
    arrays["q"] = pa.array(table.q[s_idx, a_idx].astype(float), pa.float64())
    arrays["visits"] = pa.array(table.visits[s_idx, a_idx].astype(np.int64), pa.int64())
    md = {QTABLE_KEY: json.dumps(meta), CONTRACT_KEY: CONTRACT_VERSION}
    if isinstance(encoder, CurrentEncoder):
        md[POLICY_KEY] = json.dumps(_policy_spec(encoder))
    pa_table = pa.table(arrays).replace_schema_metadata(md)
    with cio.atomic_output(path) as tmp:
        pq.write_table(pa_table, tmp)
    return meta


def read_qtable(path: str | Path) -> QTableFile:
    """Read a Q-table file written by :func:`write_qtable`.

    Raises
    ------
    ModelError
        Unreadable, not Parquet, or not a cvatool Q-table (missing metadata or columns).
    """
    p = Path(path)
    try:
        pt = pq.read_table(p)
    except (OSError, ValueError, pa.ArrowException) as err:
        raise ModelError(p, f"cannot read Q-table ({' '.join(str(err).split())})") from err
    raw = (pt.schema.metadata or {}).get(QTABLE_KEY.encode())
    if raw is None:
        raise ModelError(p, f"not a cvatool Q-table (no {QTABLE_KEY!r} metadata)")
    try:
        meta = json.loads(raw)
        encoder = encoder_from_dict(meta["state"])
        n_actions = int(meta["n_actions"])
    except (ValueError, KeyError, TypeError) as err:
        raise ModelError(p, f"bad {QTABLE_KEY!r} metadata ({err})") from err
    cols = encoder.state_columns
    missing = [c for c in [*cols, "action", "q", "visits"] if c not in pt.column_names]
    if missing:
        raise ModelError(p, f"Q-table lacks columns {missing}")
    codes = (
        np.column_stack([pt.column(c).to_numpy().astype(CODE_DTYPE) for c in cols])
        if cols
        else np.zeros((pt.num_rows, 0), dtype=CODE_DTYPE)
    )
    action = pt.column("action").to_numpy().astype(np.int64)
    if np.any((action < 0) | (action >= n_actions)):
        raise ModelError(p, f"actions outside 0..{n_actions - 1}")
    index = StateIndex(len(cols))
    table = QTable(index, n_actions)
    s = table.state_ids(codes)
    table.q[s, action] = pt.column("q").to_numpy()
    table.visits[s, action] = pt.column("visits").to_numpy()
    return QTableFile(table, encoder, meta)


def load_schema() -> dict[str, Any]:
    """The JSON Schema of the ``cvatool.qtable`` metadata document (package data)."""
    from ..io import load_schema as schema

    return schema("qtable")

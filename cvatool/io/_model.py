"""The model file (docs/contract.md, section 3): the one reader and the one writer of its JSON.

``read_model`` is the only way a model file becomes a
:class:`~cvatool.ident.model.Model`: it checks the contract version, the
required keys, the shapes and the estimator's layout, and records the file's
path and sha256.  ``write_model`` is the only writer; ``model_to_dict`` is
the document both write (files, ``--json`` lines, Q-table metadata).

Keys beyond the required ones (docs/contract.md, section 3): ``log_det_R``, ``aic``,
``input_mean`` (m), ``output_mean`` (p), ``output_variance`` (p),
``skipped_windows``, ``windows``, ``options`` (the search options),
``source`` (the log), ``notes``; ``estimator = {"matrix": n x l(m+p),
"past_mean": l(m+p), "layout": "u(t-1..t-l),y(t-1..t-l)"}``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..contract import CONTRACT_VERSION
from ..errors import LogError, ModelError, OptionError
from ..ident.model import LAYOUT, Identification, Model
from ..ident.options import SearchOptions, SearchRow
from ._atomic import write_json_atomic
from ._detect import format_of
from ._json import json_safe

LOG_KINDS = {"parquet": "Parquet", "mcap": "MCAP"}

REQUIRED = (
    "contract",
    "agent",
    "inputs",
    "outputs",
    "m",
    "p",
    "l",
    "k",
    "n",
    "n_over_p",
    "n_samples",
    "theta",
    "noise_covariance",
    "estimator",
    "canonical_correlations",
    "search",
)
"""The keys a model must have (docs/contract.md, section 3)."""


def model_to_dict(model: Identification) -> dict[str, Any]:
    """The JSON document of a model (docs/contract.md, section 3; non-finite numbers as null)."""
    source = model.source if isinstance(model, Model) else "<memory>"
    doc: dict[str, Any] = {
        "contract": CONTRACT_VERSION,
        "agent": model.agent,
        "inputs": list(model.inputs),
        "outputs": list(model.outputs),
        "m": model.m,
        "p": model.p,
        "l": model.l,
        "k": model.k,
        "n": model.n,
        "n_over_p": model.n_over_p,
        "n_samples": model.n_samples,
        "theta": {name: getattr(model, name) for name in ("A", "B", "C", "D")},
        "noise_covariance": model.noise_covariance,
        "estimator": {"matrix": model.estimator, "past_mean": model.past_mean, "layout": LAYOUT},
        "canonical_correlations": model.canonical_correlations,
        "search": [_row_dict(r) for r in model.search],
        "log_det_R": model.log_det_R,
        "aic": model.aic,
        "input_mean": model.input_mean,
        "output_mean": model.output_mean,
        "output_variance": model.output_variance,
        "windows": model.windows,
        "skipped_windows": model.skipped_windows,
        "options": None if model.options is None else model.options.to_dict(),
        "source": source,
        "notes": list(model.notes),
    }
    out: dict[str, Any] = json_safe(doc)
    return out


def _arr(v: Any, shape: tuple[int, ...]) -> np.ndarray | None:
    try:
        a = np.array(v, dtype=np.float64)  # null -> nan
    except (TypeError, ValueError):
        return None
    if a.size == 0 and math.prod(shape) == 0:
        return a.reshape(shape)
    return a if a.shape == shape else None


def _row_dict(r: SearchRow) -> dict[str, Any]:
    """A search row as JSON; ``note`` only where there is one."""
    d = dataclasses.asdict(r)
    if d["note"] is None:
        del d["note"]
    return d


def _num(v: Any) -> float:
    return math.nan if v is None else float(v)


def _row(r: Mapping[str, Any]) -> SearchRow:
    count, label = r.get("n_windows"), r.get("windows")
    return SearchRow(
        l=int(r["l"]),
        k=int(r["k"]),
        n=int(r["n"]),
        log_det_R=_num(r["log_det_R"]),
        aic=_num(r["aic"]),
        n_windows=None if count is None else int(count),
        windows=None if label is None else str(label),
        selected=bool(r.get("selected", False)),
        note=None if r.get("note") is None else str(r["note"]),
    )


def _rows(source: str, rows: Any) -> tuple[SearchRow, ...]:
    try:
        return tuple(_row(r) for r in rows)
    except (KeyError, TypeError, ValueError) as err:
        raise ModelError(source, f"bad search row ({type(err).__name__}: {err})") from None


def _options(source: str, raw: Any) -> SearchOptions | None:
    if raw is None:
        return None
    if not isinstance(raw, Mapping):
        raise ModelError(source, "'options' is not an object")
    known = {f.name for f in dataclasses.fields(SearchOptions)}
    try:
        return SearchOptions(**{k: v for k, v in raw.items() if k in known})
    except (OptionError, TypeError) as err:
        raise ModelError(source, f"bad search options ({err})") from None


def model_from_dict(d: Any, source: str = "<memory>", *, file: str = "", sha256: str = "") -> Model:
    """Check a model's JSON document and build its :class:`Model` (see :func:`model_to_dict`).

    Parameters
    ----------
    d : object
        The parsed JSON document.
    source : str
        Where the document came from, for messages.
    file, sha256 : str
        The file it was read from and the sha256 of its bytes.

    Raises
    ------
    ModelError
        Not an object, another contract version, a missing key, inconsistent
        shapes, or an estimator of another layout.
    """
    if not isinstance(d, Mapping):
        raise ModelError(source, "a model file must hold a JSON object")
    version = d.get("contract")
    if version != CONTRACT_VERSION:
        raise ModelError(
            source, f"contract version {version!r} is not supported (expected {CONTRACT_VERSION!r})"
        )
    for key in REQUIRED:
        if key not in d:
            raise ModelError(source, f"missing key {key!r}")
    theta, est = d["theta"], d["estimator"]
    if not isinstance(theta, Mapping) or not isinstance(est, Mapping):
        raise ModelError(source, "'theta' and 'estimator' must be objects")
    for key in ("A", "B", "C", "D"):
        if key not in theta:
            raise ModelError(source, f"missing key 'theta.{key}'")
    for key in ("matrix", "past_mean"):
        if key not in est:
            raise ModelError(source, f"missing key 'estimator.{key}'")
    layout = est.get("layout", LAYOUT)
    if layout != LAYOUT:
        raise ModelError(source, f"estimator layout {layout!r} is not {LAYOUT!r}")
    try:
        inputs = tuple(str(c) for c in d["inputs"])
        outputs = tuple(str(c) for c in d["outputs"])
        m, p, n, l, k = len(inputs), len(outputs), int(d["n"]), int(d["l"]), int(d["k"])
        if int(d["m"]) != m or int(d["p"]) != p:
            raise ModelError(source, "'m' and 'p' do not match 'inputs' and 'outputs'")
        counts = (int(d["n_samples"]), int(d.get("skipped_windows", 0)))
    except (TypeError, ValueError) as err:
        raise ModelError(source, f"not a usable model ({type(err).__name__}: {err})") from None
    mats = {
        key: _arr(theta[key], shape)
        for key, shape in (("A", (n, n)), ("B", (n, m)), ("C", (p, n)), ("D", (p, m)))
    }
    arrays = {
        "noise_covariance": _arr(d["noise_covariance"], (p, p)),
        "estimator": _arr(est["matrix"], (n, l * (m + p))),
        "past_mean": _arr(est["past_mean"], (l * (m + p),)),
        "input_mean": _arr(d.get("input_mean", [0.0] * m), (m,)),
        "output_mean": _arr(d.get("output_mean", [0.0] * p), (p,)),
        "output_variance": _arr(d.get("output_variance", [math.nan] * p), (p,)),
    }
    for key, value in {**mats, **arrays}.items():
        if value is None:
            raise ModelError(source, f"{key!r} has the wrong shape for m={m}, p={p}, n={n}, l={l}")
    corr = np.asarray(d["canonical_correlations"], dtype=np.float64).ravel()
    return Model(
        agent=str(d["agent"]),
        inputs=inputs,
        outputs=outputs,
        l=l,
        k=k,
        n=n,
        **mats,  # type: ignore[arg-type]
        **arrays,  # type: ignore[arg-type]
        canonical_correlations=corr,
        n_samples=counts[0],
        log_det_R=_num(d.get("log_det_R")),
        aic=_num(d.get("aic")),
        windows=str(d.get("windows") or ""),
        skipped_windows=counts[1],
        search=_rows(source, d["search"]),
        options=_options(source, d.get("options")),
        notes=tuple(str(x) for x in d.get("notes", ())),
        source=str(d.get("source", source)),
        file=file,
        sha256=sha256,
    )


def read_model(path: str | Path) -> Model:
    """Read a model file: the one loader every command and library call uses.

    Returns
    -------
    Model
        With ``file`` the path and ``sha256`` the hash of the file's bytes.

    Raises
    ------
    ModelError
        A missing file, a folder, an unreadable file, not JSON, or not a
        valid model of this contract version (see :func:`model_from_dict`).
    """
    p = Path(path)
    if not p.exists():
        raise ModelError(p, "no such file")
    if p.is_dir():
        raise ModelError(p, "is a folder, not a model file")
    try:
        with open(p, "rb") as f:
            kind = format_of(f.read(8))
            if kind is not None:  # say what it is rather than decode a log as text
                raise ModelError(
                    p,
                    f"is a {LOG_KINDS[kind]} log, not a model file (a model "
                    "file is the JSON document that identification writes)",
                )
            f.seek(0)
            raw = f.read()
    except OSError as err:
        raise ModelError(p, f"cannot read: {err.strerror or err}") from err
    try:
        doc = json.loads(raw)
    except UnicodeDecodeError:
        raise ModelError(
            p,
            "not a model file (not text: a model file is the JSON document "
            "that identification writes)",
        ) from None
    except json.JSONDecodeError as err:
        raise ModelError(p, f"not JSON: {err}") from err
    return model_from_dict(doc, str(p), file=str(p), sha256=hashlib.sha256(raw).hexdigest())


def write_model(model: Identification, path: str | Path) -> None:
    """Write a model file (docs/contract.md, section 3) atomically, creating its folder.

    Raises
    ------
    LogError
        The file cannot be written.
    """
    target = Path(path)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise LogError(target.parent, f"cannot create the folder: {err.strerror or err}") from err
    write_json_atomic(target, model_to_dict(model))

"""The state estimators of identified models, as the learner needs them.

A model JSON file (CONTRACT section 3, written by ``cvatool identify``) holds
``estimator = {"matrix": n x l(m+p), "past_mean": l(m+p), "layout":
"u(t-1..t-l),y(t-1..t-l)"}``, so that (paper Eq. 5)::

    mu(t) = matrix @ (p(t) - past_mean),
    p(t) = [u(t-1); ...; u(t-l); y(t-1); ...; y(t-l)].

This module reads only the keys it needs from the JSON dictionary, so the
learner does not depend on the rest of the model's representation.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import ModelError, OptionError

TASK_AGENTS: dict[str, tuple[str, ...]] = {
    "shoot": ("ball", "goal", "line"),
    "pass": ("ball", "agent"),
}
"""The agents whose states make the learner's state, per task (paper, Table 4)."""

LAYOUT = "u(t-1..t-l),y(t-1..t-l)"


@dataclass(frozen=True)
class AgentEstimator:
    """What maps one agent's past window to its CVA state mu(t).

    Attributes
    ----------
    agent : str
        Agent name (``y.<agent>.*`` columns).
    inputs, outputs : tuple of str
        Input and output column names, in the model's order.
    l, n : int
        Past length and state dimension.
    matrix : numpy.ndarray, (n, l (m + p))
        Rows of ``[I_n 0] U`` (paper step 3).
    past_mean : numpy.ndarray, (l (m + p),)
        Mean removed from p(t) before ``matrix``.
    output_mean, output_std : numpy.ndarray or None, (p,)
        Per-feature mean and standard deviation of the identification data,
        when the model file has them (used to standardize the ``current`` state).
    sha256 : str
        Hash of the model file's bytes ("" when built in memory).
    source : str
        Where the model came from.
    """

    agent: str
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    l: int
    n: int
    matrix: NDArray[np.float64]
    past_mean: NDArray[np.float64]
    output_mean: NDArray[np.float64] | None = None
    output_std: NDArray[np.float64] | None = None
    sha256: str = ""
    source: str = "<memory>"

    @property
    def m(self) -> int:
        """Input dimension."""
        return len(self.inputs)

    @property
    def p(self) -> int:
        """Output dimension (the paper's q)."""
        return len(self.outputs)

    @classmethod
    def from_dict(
        cls, d: Mapping[str, Any], source: str = "<memory>", sha256: str = ""
    ) -> AgentEstimator:
        """Build from a model JSON dictionary; ``ModelError`` names what is wrong."""
        try:
            est = d["estimator"]
            agent = str(d["agent"])
            inputs = tuple(str(c) for c in d["inputs"])
            outputs = tuple(str(c) for c in d["outputs"])
            l_, n = int(d["l"]), int(d["n"])
            matrix = np.asarray(est["matrix"], dtype=float).reshape(n, -1)
            past_mean = np.asarray(est["past_mean"], dtype=float).ravel()
        except (KeyError, TypeError, ValueError) as err:
            problem = f"not a usable model file ({type(err).__name__}: {err})"
            raise ModelError(source, problem) from err
        width = l_ * (len(inputs) + len(outputs))
        if matrix.shape != (n, width) or past_mean.shape != (width,):
            raise ModelError(
                source,
                f"estimator has matrix {matrix.shape} and past_mean {past_mean.shape}, "
                f"expected ({n}, {width}) and ({width},) for l={l_}, m={len(inputs)}, "
                f"p={len(outputs)}",
            )
        layout = est.get("layout", LAYOUT) if isinstance(est, Mapping) else LAYOUT
        if layout != LAYOUT:
            raise ModelError(source, f"estimator layout {layout!r} is not {LAYOUT!r}")
        mean = d.get("output_mean")
        var = d.get("output_variance")
        out_mean = np.asarray(mean, dtype=float) if mean is not None else None
        out_std = np.sqrt(np.asarray(var, dtype=float)) if var is not None else None
        return cls(agent, inputs, outputs, l_, n, matrix, past_mean, out_mean, out_std,
                   sha256, source)

    def truncated(self, k: int) -> AgentEstimator:
        """The estimator of the first ``k`` canonical states only (the most correlated ones)."""
        if not 1 <= k <= self.n:
            raise OptionError("dims", k, f"1..{self.n}",
                              f"agent {self.agent!r} has {self.n} states; cannot keep {k}")
        return replace(self, n=k, matrix=self.matrix[:k].copy())

    def to_dict(self) -> dict[str, Any]:
        """The keys :meth:`from_dict` reads (enough to rebuild the state estimator)."""
        d: dict[str, Any] = {
            "agent": self.agent,
            "inputs": list(self.inputs),
            "outputs": list(self.outputs),
            "l": self.l,
            "n": self.n,
            "estimator": {
                "matrix": self.matrix.tolist(),
                "past_mean": self.past_mean.tolist(),
                "layout": LAYOUT,
            },
            "sha256": self.sha256,
            "source": self.source,
        }
        if self.output_mean is not None and self.output_std is not None:
            d["output_mean"] = self.output_mean.tolist()
            d["output_variance"] = (self.output_std**2).tolist()
        return d


def load_estimator(path: str | Path) -> AgentEstimator:
    """Read one model JSON file (its estimator, inputs, outputs, l, n)."""
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as err:
        raise ModelError(p, f"cannot read model file ({err.strerror or err})") from err
    try:
        d = json.loads(raw)
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ModelError(p, f"not JSON ({err})") from err
    if not isinstance(d, Mapping):
        raise ModelError(p, "not a model file (top level is not an object)")
    return AgentEstimator.from_dict(d, str(p), hashlib.sha256(raw).hexdigest())


def task_agents(task: str, agents: Sequence[str] | None = None) -> tuple[str, ...]:
    """The agents of ``task`` (or the explicit subset ``agents`` of them)."""
    if task not in TASK_AGENTS:
        raise OptionError("task", task, tuple(TASK_AGENTS))
    if agents is None:
        return TASK_AGENTS[task]
    extra = [a for a in agents if a not in TASK_AGENTS[task]]
    if extra:
        raise OptionError("agents", extra, TASK_AGENTS[task],
                          f"agents {extra} are not in task {task!r} "
                          f"({', '.join(TASK_AGENTS[task])})")
    return tuple(agents)


def load_task_models(
    folder: str | Path, task: str, agents: Sequence[str] | None = None
) -> list[AgentEstimator]:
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
    out = []
    for agent in wanted:
        est = load_estimator(root / f"{agent}.json")
        if est.agent != agent:
            raise ModelError(
                est.source, f"is the model of agent {est.agent!r}, expected {agent!r}"
            )
        bad = [c for c in est.outputs if not c.startswith(f"y.{agent}.")]
        if bad:
            raise ModelError(est.source, f"outputs {bad} are not columns of agent {agent!r}")
        out.append(est)
    inputs = {e.inputs for e in out}
    if len(inputs) > 1:
        raise ModelError(root, f"models disagree on the inputs: {sorted(inputs)}")
    return out

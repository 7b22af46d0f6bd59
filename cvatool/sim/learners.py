"""The learner's policy of a simulated log, from its name, a function, a Q-table or a factory."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

from ..errors import OptionError
from .agents import (
    BatchPolicy,
    HeldRandomPolicy,
    MixedPolicy,
    PolicyFactory,
    PolicyFn,
    load_policy,
    random_policy,
    scripted_policy,
)
from .settings import Settings
from .vec import VecSoccerEnv

Policy = str | Path | Callable[[NDArray[np.float64]], NDArray[np.int64]] | Any | None
"""What :func:`cvatool.sim.run` accepts as the learner's policy."""


class _Stateless:
    """A function ``obs -> actions`` (with an optional per-episode reset) as a BatchPolicy."""

    def __init__(
        self, fn: PolicyFn, on_end: Callable[[NDArray[np.bool_]], None] | None = None
    ) -> None:
        self.fn, self.on_end = fn, on_end

    def reset(self, obs: NDArray[np.float64], feature_names: Sequence[str]) -> NDArray[np.int64]:
        return np.asarray(self.fn(obs), dtype=np.int64)

    def step(
        self,
        obs: NDArray[np.float64],
        ended: NDArray[np.bool_],
        final_obs: NDArray[np.float64] | None,
    ) -> NDArray[np.int64]:
        if self.on_end is not None:
            self.on_end(ended)
        return np.asarray(self.fn(obs), dtype=np.int64)


def _make_policy(
    policy: Policy,
    task: str,
    n: int,
    settings: Settings,
    rng: np.random.Generator,
    seed: int,
    env: VecSoccerEnv | None = None,
) -> BatchPolicy:
    """The learner's policy over a batch of ``n`` environments (``env``: for the oracle)."""
    if policy is None:
        policy = "explore" if task == "explore" else "random"
    if hasattr(policy, "make"):  # a PolicyFactory: a fresh policy for each batch
        return cast(PolicyFactory, policy).make(seed)
    if hasattr(policy, "reset") and hasattr(policy, "step"):
        return cast(BatchPolicy, policy)
    if callable(policy):
        return _Stateless(policy)
    name = str(policy)
    if name == "explore":
        e = settings.explore
        held = HeldRandomPolicy(n, e.hold_min, e.hold_max, rng)
        return _Stateless(held, held.reset)
    if name == "random":
        return _Stateless(lambda obs: random_policy(obs, rng))
    if name == "scripted":
        w = float(settings.camera.width_px)
        return _Stateless(lambda obs: scripted_policy(obs, image_width=w))
    if name == "mixed":
        e = settings.explore
        mixed = MixedPolicy(
            n, e.hold_min, e.hold_max, rng, image_width=float(settings.camera.width_px)
        )
        return _Stateless(mixed, mixed.reset)
    if name == "oracle":
        if task == "explore" or env is None:
            raise OptionError(
                "policy",
                name,
                "a policy of the shoot or pass task",
                "the oracle plans for the shoot and pass tasks only",
            )
        from .oracle import OraclePolicy

        return OraclePolicy(env)
    if not Path(name).is_file():
        raise OptionError(
            "policy",
            name,
            "'explore', 'random', 'scripted', 'mixed', 'oracle' or a Q-table file",
            f"{name!r}: not 'explore', 'random', 'scripted', 'mixed', "
            "'oracle' nor an existing Q-table file",
        )
    return _Stateless(load_policy(name))

"""Running windows for a batch of environments: the online use of a state encoder.

Each environment keeps its last ``H + 1`` observations and ``H`` inputs
(``H`` = the encoder's history), so that :meth:`StateStream.step` gives the
same codes as :meth:`~cvatool.rl.states.StateEncoder.encode_log` on the same
data; an environment whose episode ended restarts with the new episode's
first observation.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .memory import LostMemory
from .states import StateEncoder

__all__ = ["StateStream"]


class StateStream:
    """Running windows for a batch of environments (online use of an encoder).

    Parameters
    ----------
    encoder : StateEncoder
    feature_names : sequence of str
        Names of the environment's observation columns.
    num_envs : int
    """

    def __init__(self, encoder: StateEncoder, feature_names: Sequence[str], num_envs: int) -> None:
        self.encoder = encoder
        self.idx = encoder.column_index(feature_names)
        h, f, m = encoder.history, len(encoder.obs_columns), len(encoder.input_columns)
        self.y = np.full((num_envs, h + 1, f), np.nan)
        self.u = np.full((num_envs, h, m), np.nan)
        self.n = np.zeros(num_envs, dtype=np.int64)
        self.memory = (
            LostMemory(encoder.groups, num_envs, len(encoder.state_columns))
            if encoder.remember_lost
            else None
        )

    def reset(self, obs: ArrayLike) -> NDArray[np.int32]:
        """Start every environment at ``obs`` (B, F); return the codes (B, d)."""
        self.y[:] = np.nan
        self.u[:] = np.nan
        self.y[:, 0] = np.asarray(obs, dtype=float)[:, self.idx]
        self.n[:] = 1
        codes = self.encoder.encode(self.u, self.y, self.n)
        if self.memory is not None:
            self.memory.forget(np.ones(self.n.size, dtype=bool))
            codes = self.memory.apply(codes)
        return codes

    def step(
        self,
        u: ArrayLike,
        obs: ArrayLike,
        ended: ArrayLike,
        final_obs: ArrayLike | None = None,
    ) -> tuple[NDArray[np.int32], NDArray[np.int32]]:
        """Advance one tick.

        Parameters
        ----------
        u : array_like, (B, m)
            The inputs just applied (in the encoder's input order).
        obs : array_like, (B, F)
            The new observations (a new episode's first one where ``ended``).
        ended : array_like of bool, (B,)
            Environments whose episode ended in this tick (and were reset).
        final_obs : array_like, (B, F), optional
            The ended episodes' last observations.

        Returns
        -------
        codes : numpy.ndarray, (B, d)
            The state now (of the new episode where ``ended``).
        final_codes : numpy.ndarray, (B, d)
            The state at the end of the hold: the last state of the ended
            episode where ``ended`` (used to bootstrap a truncated episode).
        """
        ob = np.asarray(obs, dtype=float)[:, self.idx]
        e = np.asarray(ended, dtype=bool)
        last = ob if final_obs is None else np.asarray(final_obs, dtype=float)[:, self.idx]
        if self.y.shape[1] > 1:
            self.y[:, 1:] = self.y[:, :-1]
        if self.u.shape[1] > 0:
            self.u[:, 1:] = self.u[:, :-1]
            self.u[:, 0] = np.asarray(u, dtype=float)
        self.y[:, 0] = np.where(e[:, None], last, ob)
        self.n += 1
        final_codes = self.encoder.encode(self.u, self.y, self.n)
        if self.memory is not None:
            final_codes = self.memory.apply(final_codes)
        codes = final_codes.copy()
        if e.any():
            self.y[e] = np.nan
            self.u[e] = np.nan
            self.y[e, 0] = ob[e]
            self.n[e] = 1
            new = self.encoder.encode(self.u[e], self.y[e], self.n[e])
            if self.memory is not None:
                self.memory.forget(e)
                new = self.memory.apply(new, e)
            codes[e] = new
        return codes, final_codes

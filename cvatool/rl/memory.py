"""Where a lost agent was last seen: an optional refinement of the ``lost`` code.

With plain codes, every moment an agent is unobserved (or its window is
incomplete) is one state, ``LOST`` in all of its elements, whatever happened
before: the learner cannot know on which side the ball left the image.  With
this memory, a lost agent that was seen earlier in the episode gets the codes
``-2 - c`` of its last seen cells ``c`` instead ("lost, last seen in cell c");
before its first sighting it stays ``LOST``.  Code ``-2 - c`` is below
``LOST = -1`` for every cell ``c >= 0``, so the three cases never collide.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .quantize import CODE_DTYPE, LOST


def remember_log(
    codes: ArrayLike, groups: Sequence[slice], episode: ArrayLike
) -> NDArray[np.int32]:
    """Apply the memory to the codes (T, d) of a log (rows of an episode contiguous, in order)."""
    c = np.array(codes, dtype=CODE_DTYPE)
    ep = np.asarray(episode)
    t = c.shape[0]
    if t == 0:
        return c
    starts = np.ones(t, dtype=bool)
    starts[1:] = ep[1:] != ep[:-1]
    ep_first = np.flatnonzero(starts)[np.cumsum(starts) - 1]
    rows = np.arange(t)
    for g in groups:
        block = c[:, g]
        valid = (block != LOST).all(axis=1)
        last = np.maximum.accumulate(np.where(valid, rows, -1))
        use = ~valid & (last >= ep_first)
        block[use] = -2 - block[last[use]]
        c[:, g] = block
    return c


class LostMemory:
    """The same memory for a batch of environments, one tick at a time.

    Parameters
    ----------
    groups : sequence of slice
        Code columns of each agent.
    num_envs : int
    n_dims : int
    """

    def __init__(self, groups: Sequence[slice], num_envs: int, n_dims: int) -> None:
        self.groups = list(groups)
        self.last = np.full((num_envs, n_dims), LOST, dtype=CODE_DTYPE)

    def forget(self, mask: ArrayLike) -> None:
        """Start new episodes in the environments of ``mask``."""
        self.last[np.asarray(mask, dtype=bool)] = LOST

    def apply(self, codes: ArrayLike, mask: ArrayLike | None = None) -> NDArray[np.int32]:
        """Remember the seen agents of ``codes`` (rows of ``mask``) and recode the lost ones."""
        c = np.array(codes, dtype=CODE_DTYPE)
        rows = np.arange(self.last.shape[0]) if mask is None else np.flatnonzero(mask)
        last = self.last[rows]
        for g in self.groups:
            valid = (c[:, g] != LOST).all(axis=1)
            seen = (last[:, g] != LOST).all(axis=1)
            last[valid, g] = c[valid, g]
            use = ~valid & seen
            block = c[:, g]
            block[use] = -2 - last[use, g]
            c[:, g] = block
        self.last[rows] = last
        return c

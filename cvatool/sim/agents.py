"""Who drives the robots: the opponent's fixed strategies and the learner's policies.

Opponent strategies (``--opponent``): ``none``, ``stationary`` (always
``(0, 0)``), ``random`` (a uniform random action held for a uniform random
``opponent.random_hold_min``..``random_hold_max`` steps), ``forward-left``
(``(1, 1)``), ``forward-right`` (``(1, -1)``), ``chaser`` (forward, turning
towards the ball's true bearing when it is off by more than
``opponent.chaser_deadband_deg``), and ``policy:PATH`` (greedy in a Q-table
file, on the features of its own camera: ball, goal and line, occluded by the
learner: the policy object a :class:`PolicyFactory` makes, such as
``cvatool.rl``'s greedy policy of a ``cvatool learn`` table of any state
kind, else the minimal form of :func:`load_policy`).  The simulator never
imports the learner: a policy is an object it is given.

Learner policies are functions over observation batches ``(B, F) -> (B,)``
action ids: :func:`scripted_policy`, :func:`random_policy`,
:class:`HeldRandomPolicy` (the ``explore`` task's persistently exciting
actions) and :func:`load_policy`.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from ..errors import ModelError, OptionError
from .world import ACTIONS, STOP, World, action_id

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]
PolicyFn = Callable[[FloatArray], IntArray]
"""A learner policy: observations ``(B, F)`` -> action ids ``(B,)``."""

STRATEGIES = ("none", "stationary", "random", "forward-left", "forward-right", "chaser")
"""The fixed strategies; ``policy:PATH`` is accepted besides them."""

FORWARD = action_id(1, 0)
LEFT = action_id(1, 1)
RIGHT = action_id(1, -1)
BACK = action_id(-1, 0)


def check_strategy(name: str) -> str:
    """Return ``name`` if it is a valid ``--opponent`` value.

    Raises
    ------
    OptionError
        Naming the valid strategies.
    """
    if name in STRATEGIES or (name.startswith("policy:") and len(name) > len("policy:")):
        return name
    raise OptionError(
        "opponent",
        name,
        (*STRATEGIES, "policy:PATH"),
        f"unknown opponent strategy {name!r}; use one of {', '.join(STRATEGIES)} or policy:PATH",
    )


def scripted_policy(
    obs: FloatArray, *, image_width: float = 256.0, deadband_px: float = 8.0
) -> IntArray:
    """Drive at the ball's image position (the ``shoot`` task's baseline).

    Forward, turning towards the side of the image where the ball is; straight
    when it is within ``deadband_px`` of the centre column; when the ball is not
    seen, straight back (which brings a ball beside or behind into view).  On
    the ``shoot`` task it scores about 23 % (a search circle, ``(1, 1)``, when
    the ball is lost scores about 9 %; see ``python -m cvatool.sim.sample_data
    --shoot-check``).

    Parameters
    ----------
    obs : ndarray, shape (B, F)
        Observations whose first column is ``y.ball.xc``.
    image_width : float
        Image width (px).
    deadband_px : float
        Half-width of the straight-ahead band (px).

    Returns
    -------
    ndarray of int, shape (B,)
    """
    err = obs[:, 0] - image_width / 2
    act = np.where(err < -deadband_px, LEFT, np.where(err > deadband_px, RIGHT, FORWARD))
    return np.where(np.isnan(err), BACK, act).astype(np.int64)


def random_policy(obs: FloatArray, rng: np.random.Generator) -> IntArray:
    """A uniformly random action id for every row of ``obs`` (shape ``(B, F)``)."""
    out: IntArray = rng.integers(0, len(ACTIONS), size=(obs.shape[0],), dtype=np.int64)
    return out


class HeldRandomPolicy:
    """Uniform random actions, each held for a uniform random number of steps.

    Parameters
    ----------
    n : int
        Batch size.
    hold_min, hold_max : int
        Range of the hold (steps, inclusive).
    rng : numpy.random.Generator
    """

    def __init__(self, n: int, hold_min: int, hold_max: int, rng: np.random.Generator) -> None:
        self.hold_min, self.hold_max, self.rng = hold_min, hold_max, rng
        self.action = np.full(n, STOP, dtype=np.int64)
        self.left = np.zeros(n, dtype=np.int64)

    def reset(self, idx: IntArray | BoolArray) -> None:
        """Start a fresh hold in the environments ``idx`` at their next call."""
        self.left[idx] = 0

    def __call__(self, obs: FloatArray) -> IntArray:
        """Return the held actions, drawing new ones where a hold ran out."""
        new = self.left <= 0
        k = int(new.sum())
        if k:
            self.action[new] = self.rng.integers(0, len(ACTIONS), size=k)
            self.left[new] = self.rng.integers(self.hold_min, self.hold_max + 1, size=k)
        self.left -= 1
        return self.action.copy()


class MixedPolicy:
    """Scripted play interrupted by random held actions: logs for offline learning.

    Each environment plays in segments: with probability ``p_random`` a
    uniform random action held ``hold_min``..``hold_max`` steps, else
    :func:`scripted_policy` for as many steps; a segment is drawn at every
    episode's start and whenever the last one ends.  ``cvatool sim --policy mixed``.

    Parameters
    ----------
    n : int
        Batch size.
    hold_min, hold_max : int
        Length of a segment (steps, inclusive).
    rng : numpy.random.Generator
    p_random : float
        Share of the segments that are random.
    image_width : float
        For the script.
    """

    def __init__(
        self,
        n: int,
        hold_min: int,
        hold_max: int,
        rng: np.random.Generator,
        p_random: float = 0.5,
        image_width: float = 256.0,
    ) -> None:
        self.held = HeldRandomPolicy(n, hold_min, hold_max, rng)
        self.rng, self.p_random, self.image_width = rng, p_random, image_width
        self.scripted = np.zeros(n, dtype=bool)

    def reset(self, idx: IntArray | BoolArray) -> None:
        """Start a fresh segment in the environments ``idx`` at their next call."""
        self.held.reset(idx)

    def __call__(self, obs: FloatArray) -> IntArray:
        """The actions: held random ones or the script's, by segment."""
        new = self.held.left <= 0
        if new.any():
            self.scripted[new] = self.rng.random(int(new.sum())) >= self.p_random
        a = self.held(obs)
        script = scripted_policy(obs, image_width=self.image_width)
        return np.where(self.scripted, script, a).astype(np.int64)


class Opponent:
    """The opponent's (or partner's) fixed strategy over a batch.

    Parameters
    ----------
    strategy : str
        One of :data:`STRATEGIES` (not ``none``) or ``policy:PATH``.
    n : int
        Batch size.
    world : World
        The world it drives robot 1 of.
    rng : numpy.random.Generator
    hold : tuple of int
        ``(min, max)`` hold of the ``random`` strategy.
    deadband_deg : float
        The ``chaser``'s straight-ahead band.
    policy : PolicyFactory, optional
        For ``policy:PATH``: what makes the policy (else the file is read in
        the minimal form of :func:`load_policy`).
    """

    def __init__(
        self,
        strategy: str,
        n: int,
        world: World,
        rng: np.random.Generator,
        hold: tuple[int, int] = (1, 5),
        deadband_deg: float = 5.0,
        policy: PolicyFactory | None = None,
    ) -> None:
        self.strategy = check_strategy(strategy)
        self.world = world
        self.deadband = math.radians(deadband_deg)
        self.policy: PolicyFn | None = None
        self.greedy: BatchPolicy | None = None
        if strategy.startswith("policy:"):
            if policy is not None:
                self.greedy = policy.make(0)
            else:
                self.policy = load_policy(strategy[len("policy:") :])
        self.held = HeldRandomPolicy(n, hold[0], hold[1], rng)
        self.n = n
        self._started = False
        self._ended = np.zeros(n, dtype=bool)

    def reset(self, idx: IntArray | BoolArray) -> None:
        """Forget held actions in the environments ``idx`` (a new episode starts there)."""
        self.held.reset(idx)
        self._ended[idx] = True

    def act(self, own_obs: FloatArray | None) -> IntArray:
        """Return the opponent's action ids ``(B,)``.

        Parameters
        ----------
        own_obs : ndarray, shape (B, 12), or None
            Its own camera's ball, goal and line features (only ``policy:PATH``
            needs them).
        """
        s = self.strategy
        if s == "stationary":
            return np.full(self.n, STOP, dtype=np.int64)
        if s == "forward-left":
            return np.full(self.n, LEFT, dtype=np.int64)
        if s == "forward-right":
            return np.full(self.n, RIGHT, dtype=np.int64)
        if s == "random":
            return self.held(np.empty((self.n, 0)))
        if s == "chaser":
            w = self.world
            bearing = np.arctan2(w.by - w.ry[:, 1], w.bx - w.rx[:, 1]) - w.th[:, 1]
            bearing = np.remainder(bearing + math.pi, 2 * math.pi) - math.pi
            return np.where(
                bearing > self.deadband, LEFT, np.where(bearing < -self.deadband, RIGHT, FORWARD)
            ).astype(np.int64)
        assert own_obs is not None
        if self.greedy is not None:
            from .camera import feature_names

            if not self._started:
                self._started = True
                a = self.greedy.reset(own_obs, feature_names(False))
            else:
                a = self.greedy.step(own_obs, self._ended.copy(), None)
            self._ended[:] = False
            return np.asarray(a, dtype=np.int64)
        assert self.policy is not None
        return self.policy(own_obs)

    @property
    def needs_camera(self) -> bool:
        """Whether :meth:`act` needs the opponent's own observations."""
        return self.policy is not None or self.greedy is not None


class BatchPolicy(Protocol):
    """A stateful batched policy (``cvatool.rl``'s protocol, e.g. its greedy Q policy)."""

    def reset(self, obs: FloatArray, feature_names: Sequence[str]) -> IntArray:
        """First actions, from the first observations (B, F)."""
        ...

    def step(self, obs: FloatArray, ended: BoolArray, final_obs: FloatArray | None) -> IntArray:
        """Next actions (``ended`` environments are in a new episode)."""
        ...


class PolicyFactory(Protocol):
    """Makes a fresh :class:`BatchPolicy` for each batch of environments.

    ``cvatool.rl.greedy_policy_factory(path)`` is one: the greedy policy of a
    ``cvatool learn`` Q-table.  ``str(factory)`` names it in a log's metadata.
    """

    def make(self, seed: int | None) -> BatchPolicy:
        """A new policy whose randomness is seeded with ``seed``."""
        ...


POLICY_METADATA_KEY = "cvatool.policy"


def load_policy(path: str | Path) -> PolicyFn:
    """Load a greedy policy from a Q-table Parquet file.

    Minimal format assumed here (until ``cvatool learn`` fixes its own): one
    row per state-action with integer state columns ``s.<i>`` (one per state
    dimension, code -1 = not observed), ``action`` (id 0..6) and ``q``; and
    the file metadata key ``cvatool.policy``, a JSON object
    ``{"features": [...], "edges": [[...], ...]}`` giving for each state column
    the observation column it quantizes (a name of
    :func:`~cvatool.sim.camera.feature_names`) and its increasing bin edges
    (``code = searchsorted(edges, value, side="right")``; NaN -> -1).  The
    policy picks the action of largest ``q`` in the observed state, and
    ``(1, 1)`` (a search circle) in a state the table does not hold.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    callable
        Observations ``(B, F)`` (columns of ``feature_names(False)`` first) ->
        action ids ``(B,)``.

    Raises
    ------
    ModelError
        When the file cannot be read or lacks the columns or metadata above.
    """
    import pyarrow.parquet as pq

    from .camera import feature_names

    p = Path(path)
    try:
        table = pq.read_table(p)
    except (OSError, ValueError) as err:
        raise ModelError(p, f"cannot read the policy's Q-table: {err}") from err
    meta = table.schema.metadata or {}
    raw = meta.get(POLICY_METADATA_KEY.encode())
    cols = [c for c in table.column_names if c.startswith("s.")]
    have = set(table.column_names)
    if raw is None or not cols or "action" not in have or "q" not in have:
        raise ModelError(
            p,
            f"a policy Q-table needs columns s.*, action, q and the metadata "
            f"key {POLICY_METADATA_KEY}",
        )
    try:
        spec = json.loads(raw)
        features = [str(f) for f in spec["features"]]
        edges = [np.asarray(e, dtype=float) for e in spec["edges"]]
    except (ValueError, KeyError, TypeError) as err:
        raise ModelError(p, f"bad {POLICY_METADATA_KEY} metadata: {err}") from err
    names = feature_names(False)
    if (
        len(features) != len(cols)
        or len(edges) != len(cols)
        or any(f not in names for f in features)
    ):
        raise ModelError(
            p,
            f"{POLICY_METADATA_KEY} must name one observation column "
            f"({', '.join(names)}) and its edges per state column",
        )
    df = table.to_pandas()
    best = df.sort_values("q", ascending=False, kind="stable")
    best = best.drop_duplicates(subset=cols, keep="first")
    lookup = {
        tuple(int(c) for c in row): int(a)
        for row, a in zip(best[cols].to_numpy(np.int64), best["action"], strict=True)
    }
    fidx = [names.index(f) for f in features]

    def policy(obs: FloatArray) -> IntArray:
        state = np.empty((obs.shape[0], len(fidx)), dtype=np.int64)
        for j, (fi, e) in enumerate(zip(fidx, edges, strict=True)):
            col = obs[:, fi]
            state[:, j] = np.where(np.isnan(col), -1, np.searchsorted(e, col, side="right"))
        return np.array([lookup.get(tuple(row), LEFT) for row in state.tolist()], dtype=np.int64)

    return policy

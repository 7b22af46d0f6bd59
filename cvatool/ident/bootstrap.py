"""The episode bootstrap of the l/n search: how sure is an agent's (l, n).

The resampling unit is the episode (a cluster, or block, bootstrap: Davison
& Hinkley 1997, Sec. 3.8; Efron & Tibshirani 1993, Ch. 8): windows within an
episode are dependent, episodes are not.  Replicate ``b`` draws E episodes
with replacement (multinomial counts ``w_b``, E = the log's episodes) and
runs the same search on the statistics of the episodes drawn, counted
``w_b[e]`` times each.  The per-episode statistics are accumulated in one
pass (:func:`cvatool.ident.episodes.accumulate_episodes`), so a replicate
costs one weighted sum of small matrices and one search, never a re-read of
the data.  A replicate is the same as identifying the log made by
concatenating the episodes drawn (to rounding).

Randomness: the counts come from ``numpy.random.default_rng`` on a
``numpy.random.SeedSequence``; its entropy is kept in the result, so any run
can be repeated exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..errors import IdentificationError, OptionError
from .episodes import EpisodeStats
from .model import Identification
from .options import SearchOptions
from .procedure import search

__all__ = ["AgentBootstrap", "Bootstrap", "ReplicateFit", "bootstrap", "resample_weights"]

Seed = int | np.random.SeedSequence | None


@dataclass(frozen=True)
class ReplicateFit:
    """What one replicate's search selected, for the classification (n/p, l) and its dB.

    Attributes
    ----------
    l, n, q : int
        Selected horizon and order; output dimension (the p of n/p).
    log_det_R : float
    output_variance, noise_variance : ndarray, shape (q,)
        Each feature's variance over the windows and the one-step error
        variance ``R_ii`` (the predictability of :mod:`cvatool.classify.space`).
    """

    l: int
    n: int
    q: int
    log_det_R: float
    output_variance: NDArray[np.float64]
    noise_variance: NDArray[np.float64]

    @classmethod
    def of(cls, ident: Identification) -> ReplicateFit:
        """The replicate record of an identification."""
        return cls(
            ident.l,
            ident.n,
            ident.p,
            float(ident.log_det_R),
            np.asarray(ident.output_variance, dtype=np.float64).copy(),
            np.diag(np.asarray(ident.noise_covariance, dtype=np.float64)).copy(),
        )


@dataclass(frozen=True)
class AgentBootstrap:
    """One agent's replicates, in replicate order.

    Attributes
    ----------
    agent : str
    fits : tuple of ReplicateFit or None
        None where the replicate's search failed.
    errors : tuple of str or None
        The failure's reason (None where it succeeded).
    """

    agent: str
    fits: tuple[ReplicateFit | None, ...]
    errors: tuple[str | None, ...]

    @property
    def n_ok(self) -> int:
        """Replicates that gave a model."""
        return sum(f is not None for f in self.fits)


@dataclass(frozen=True)
class Bootstrap:
    """Every agent's replicates of one log.

    Attributes
    ----------
    episodes : ndarray of int64, shape (E,)
        The log's episode ids (the resampling units).
    weights : ndarray of int64, shape (B, E)
        How often replicate b drew each episode (each row sums to E).
    entropy : int
    spawn_key : tuple of int
        The SeedSequence's: ``bootstrap(..., seed=SeedSequence(entropy,
        spawn_key=spawn_key))`` repeats the run.
    agents : dict of str to AgentBootstrap
    """

    episodes: NDArray[np.int64]
    weights: NDArray[np.int64]
    entropy: int
    spawn_key: tuple[int, ...]
    agents: dict[str, AgentBootstrap]

    @property
    def replicates(self) -> int:
        """Number of replicates B."""
        return int(self.weights.shape[0])


def _seed_sequence(seed: Seed) -> np.random.SeedSequence:
    if isinstance(seed, np.random.SeedSequence):
        return seed
    if seed is not None and (not isinstance(seed, int) or seed < 0):
        raise OptionError("seed", seed, "a non-negative integer or a SeedSequence")
    return np.random.SeedSequence(seed)


def resample_weights(
    n_episodes: int, replicates: int, seed: Seed = None
) -> tuple[NDArray[np.int64], np.random.SeedSequence]:
    """Multinomial draw counts ``(B, E)`` of E episodes drawn with replacement, and the seed.

    Raises
    ------
    OptionError
        Fewer than 2 episodes, fewer than 1 replicate, or a bad seed.
    """
    if n_episodes < 2:
        raise OptionError(
            "episodes",
            n_episodes,
            "at least 2 episodes to resample",
            f"the bootstrap resamples episodes: the log has {n_episodes}, it needs at least 2",
        )
    if not isinstance(replicates, int) or replicates < 1:
        raise OptionError("replicates", replicates, "a positive integer")
    seq = _seed_sequence(seed)
    rng = np.random.default_rng(seq)
    w = rng.multinomial(n_episodes, np.full(n_episodes, 1.0 / n_episodes), size=replicates)
    return w.astype(np.int64), seq


def bootstrap(
    episodes: EpisodeStats,
    options: SearchOptions | None = None,
    *,
    replicates: int = 200,
    seed: Seed = None,
) -> Bootstrap:
    """Resample the episodes ``replicates`` times and search every agent on each resample.

    Parameters
    ----------
    episodes : EpisodeStats
        One pass over the log (:func:`cvatool.ident.episodes.accumulate_episodes`,
        with the same ``options``).
    options : SearchOptions, optional
        The search (as for the full fit).
    replicates : int
        B.
    seed : int or SeedSequence, optional
        None draws fresh entropy (kept in the result).

    Returns
    -------
    Bootstrap
    """
    opts = options or SearchOptions()
    w, seq = resample_weights(episodes.n_episodes, replicates, seed)
    fits: dict[str, list[ReplicateFit | None]] = {a: [] for a in episodes.agents}
    errors: dict[str, list[str | None]] = {a: [] for a in episodes.agents}
    for row in w:
        stats = episodes.total(row)
        for a, st in stats.stats.items():
            # cv-1se folds over the episodes drawn (copies of one episode stay in one fold).
            per_episode = episodes.agents[a].resampled(row) if opts.l_rule == "cv-1se" else None
            try:
                ident = search(
                    st,
                    opts,
                    agent=a,
                    inputs=stats.inputs,
                    outputs=stats.outputs[a],
                    episodes=per_episode,
                )
            except IdentificationError as err:
                fits[a].append(None)
                errors[a].append(err.problem)
                continue
            fits[a].append(ReplicateFit.of(ident))
            errors[a].append(None)
    agents = {a: AgentBootstrap(a, tuple(fits[a]), tuple(errors[a])) for a in episodes.agents}
    entropy = seq.entropy
    return Bootstrap(
        episodes.episodes.copy(),
        w,
        int(entropy) if isinstance(entropy, int) else int(np.asarray(entropy)[0]),
        tuple(int(k) for k in seq.spawn_key),
        agents,
    )

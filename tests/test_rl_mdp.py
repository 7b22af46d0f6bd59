"""Small tabular MDPs for the learner's tests (imported by test_rl_*.py), with value iteration.

Kept apart from the learner's code: the tests compare what cvatool learns with
values computed here from the MDP's own tables.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

FEATURES = ["y.grid.s"]


def random_mdp(
    n_states: int,
    n_actions: int,
    rng: np.random.Generator,
    *,
    self_loops: bool = False,
    deterministic: bool = False,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """A random MDP: ``P[s, a, s']``, ``R[s, a]`` and a terminal mask (last state terminal)."""
    p = np.zeros((n_states, n_actions, n_states))
    for s in range(n_states - 1):
        for a in range(n_actions):
            if deterministic:
                choices = [x for x in range(n_states) if self_loops or x != s]
                p[s, a, rng.choice(choices)] = 1.0
            else:
                w = rng.random(n_states) ** 2
                if not self_loops:
                    w[s] = 0.0
                p[s, a] = w / w.sum()
    p[n_states - 1, :, n_states - 1] = 1.0
    r = rng.uniform(-1.0, 1.0, size=(n_states, n_actions))
    r[n_states - 1] = 0.0
    terminal = np.zeros(n_states, dtype=bool)
    terminal[n_states - 1] = True
    return p, r, terminal


def q_by_label(table: Any, n_states: int, n_actions: int) -> NDArray[np.float64]:
    """Rows of a learned QTable in label order (state id -> label through the index)."""
    labels = table.index.rows()[:, 0]
    q = np.full((n_states, n_actions), np.nan)
    q[labels] = table.q[: len(labels)]
    return q


def value_iteration(
    p: NDArray[np.float64],
    r: NDArray[np.float64],
    terminal: NDArray[np.bool_],
    gamma: float,
    tol: float = 1e-12,
) -> NDArray[np.float64]:
    """Optimal Q of the one-step MDP (entering a terminal state ends the episode)."""
    q = np.zeros_like(r)
    while True:
        v = np.where(terminal, 0.0, q.max(axis=1))
        q_new = r + gamma * p @ v
        if np.max(np.abs(q_new - q)) < tol:
            return q_new
        q = q_new


def hold_value_iteration(
    p: NDArray[np.float64],
    r: NDArray[np.float64],
    terminal: NDArray[np.bool_],
    gamma: float,
    max_hold: int,
    tol: float = 1e-12,
) -> NDArray[np.float64]:
    """Optimal Q of the held-action semi-MDP: hold ``a`` until the state changes or ``max_hold``.

    Worked from the tables: staying in s with probability ``p[s, a, s]`` per tick, the
    hold lasts k ticks with probability ``stay^(k-1) (1 - stay)`` (k < max_hold) and
    reaches the cap with ``stay^(max_hold - 1)``; at the cap it ends in s itself.
    """
    n_s, n_a = r.shape
    q = np.zeros_like(r)
    stay = p[np.arange(n_s), :, np.arange(n_s)]  # (S, A)
    leave = p.copy()
    leave[np.arange(n_s), :, np.arange(n_s)] = 0.0
    while True:
        v = np.where(terminal, 0.0, q.max(axis=1))
        q_new = np.zeros_like(q)
        for k in range(1, max_hold + 1):
            reach = stay ** (k - 1)  # still in s at the start of tick k
            q_new += reach * gamma ** (k - 1) * r  # reward of tick k, discounted
            q_new += reach * gamma**k * (leave @ v)  # leaving at tick k
        q_new += stay**max_hold * gamma**max_hold * v[:, None]  # cap: decide again in s
        if np.max(np.abs(q_new - q)) < tol:
            return q_new
        q = q_new


class TabularVecEnv:
    """A batch of copies of a tabular MDP with the simulator's vectorised interface."""

    def __init__(
        self,
        p: NDArray[np.float64],
        r: NDArray[np.float64],
        terminal: NDArray[np.bool_],
        num_envs: int,
        seed: int,
        *,
        time_limit: int = 50,
        start: int | None = None,
    ) -> None:
        self.p, self.r, self.terminal = p, r, terminal
        self.num_envs = num_envs
        self.feature_names = FEATURES
        self.time_limit = time_limit
        self.start = start
        self.rng = np.random.default_rng(seed)
        self.s = np.zeros(num_envs, dtype=np.int64)
        self.t = np.zeros(num_envs, dtype=np.int64)

    def _starts(self, n: int) -> NDArray[np.int64]:
        if self.start is not None:
            return np.full(n, self.start, dtype=np.int64)
        return self.rng.integers(0, self.p.shape[0] - 1, size=n)

    def reset(self) -> tuple[NDArray[np.float64], dict[str, Any]]:
        self.s = self._starts(self.num_envs)
        self.t[:] = 0
        return self.s[:, None].astype(float), {}

    def step(self, actions: NDArray[np.int64]) -> tuple[Any, ...]:
        a = np.asarray(actions)
        reward = self.r[self.s, a]
        cum = self.p[self.s, a].cumsum(axis=1)
        nxt = (self.rng.random((self.num_envs, 1)) > cum).sum(axis=1)
        self.t += 1
        term = self.terminal[nxt]
        trunc = ~term & (self.t >= self.time_limit)
        final = nxt[:, None].astype(float)
        ended = term | trunc
        self.s = np.where(ended, self._starts(self.num_envs), nxt)
        self.t[ended] = 0
        return self.s[:, None].astype(float), reward, term, trunc, {"final_obs": final}


def rollout_log(
    p: NDArray[np.float64],
    r: NDArray[np.float64],
    terminal: NDArray[np.bool_],
    episodes: int,
    rng: np.random.Generator,
    *,
    time_limit: int = 30,
    hold: int = 1,
) -> dict[str, NDArray[Any]]:
    """Random-policy episodes as log columns: y.grid.s, u.a, reward, done, episode, truncated.

    Each random action is held ``hold`` ticks (the behaviour policy of the log).
    """
    rows: dict[str, list[Any]] = {k: [] for k in ("s", "a", "reward", "done", "episode", "trunc")}
    n_s, n_a = r.shape
    for e in range(episodes):
        s = int(rng.integers(0, n_s - 1))
        a = int(rng.integers(0, n_a))
        for t in range(time_limit):
            if t % hold == 0:
                a = int(rng.integers(0, n_a))
            nxt = int(rng.choice(n_s, p=p[s, a]))
            end = bool(terminal[nxt]) or t == time_limit - 1
            rows["s"].append(s)
            rows["a"].append(a)
            rows["reward"].append(r[s, a])
            rows["done"].append(end)
            rows["episode"].append(e)
            rows["trunc"].append(end and not terminal[nxt])
            s = nxt
            if end:
                break
    return {k: np.asarray(v) for k, v in rows.items()}


def grid_frame(log: dict[str, NDArray[Any]], dt_ns: int | None = None) -> Any:
    """A :func:`rollout_log` as a contract table (a time-limit end is not ``done``: the
    contract's ``done`` is termination), with timestamps ``dt_ns`` apart if given."""
    import pandas as pd

    cols: dict[str, Any] = {} if dt_ns is None else {"timestamp": np.arange(len(log["s"])) * dt_ns}
    cols.update(
        {
            "episode": log["episode"].astype(np.int64),
            "u.a": log["a"].astype(float),
            "y.grid.s": log["s"].astype(float),
            "reward": log["reward"],
            "done": log["done"] & ~log["trunc"],
        }
    )
    return pd.DataFrame(cols)


def test_hold_iteration_equals_plain_iteration_without_self_loops() -> None:
    rng = np.random.default_rng(3)
    p, r, terminal = random_mdp(5, 3, rng)
    np.testing.assert_allclose(
        hold_value_iteration(p, r, terminal, 0.9, max_hold=7), value_iteration(p, r, terminal, 0.9)
    )


def test_hold_iteration_with_cap_one_is_plain_iteration() -> None:
    rng = np.random.default_rng(4)
    p, r, terminal = random_mdp(5, 3, rng, self_loops=True)
    np.testing.assert_allclose(
        hold_value_iteration(p, r, terminal, 0.9, max_hold=1), value_iteration(p, r, terminal, 0.9)
    )

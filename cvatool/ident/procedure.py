"""The paper's l/n search (step 2 of its "Agent Classification Procedure").

The rules where the paper is open are docs/notes.md, notes 4, 11 and 12.

:func:`search` runs on accumulated window statistics, :func:`identify` on
arrays in memory; both return an :class:`~cvatool.ident.model.Identification`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from ..errors import OptionError, SingularCovarianceError
from . import cva
from .aic import OrderFit, order_fit
from .engine import _best, _check_data, _Engine, _HorizonFailed, _min_aic
from .linalg import single_blas_thread
from .model import Identification
from .options import SearchOptions, SearchRow

if TYPE_CHECKING:
    from .episodes import EpisodeArrays


def _paper(e: _Engine, lags: list[int]) -> tuple[int, int, list[str]]:
    """Step 2 of the paper's procedure; returns (l, n, notes)."""
    opts = e.opts
    paired = opts.windows == "paired"
    last = lags[-1]
    for pos, l in enumerate(lags):
        lw = min(l + 1, last) if paired else l
        t = e.table(l, lw)
        hits = [r.n for r in t if r.log_det_R < opts.threshold]
        if hits:  # step 2(a), smallest such n (docs/notes.md, note 4)
            return l, hits[0], [f"log|R| < {opts.threshold:g} at l={l}"]
        nb = _best(t)
        if opts.l_rule == "smallest-sufficient":  # docs/notes.md, note 12
            if nb >= e.top(l) and l != last:
                continue
            l2 = next(x for x in lags if e.top(x) >= nb)
            t2 = e.table(l2, min(l2 + 1, last) if paired else l2)
            where = (
                "is inside its range"
                if nb < e.top(l)
                else f"is still at the top of its range at l_max={last}"
            )
            return (
                l2,
                _best(t2),
                [f"AIC-best n={nb} at l={l} {where}; smallest l holding it is {l2}"],
            )
        if l == last:
            return l, nb, [f"reached l_max={last}"]
        nxt = e.table(lags[pos + 1], lw if paired else lags[pos + 1])
        if opts.l_rule == "min-aic":  # literal step 2(b)
            if _min_aic(nxt) < _min_aic(t):
                continue
            return l, nb, [f"minimum AIC stopped falling after l={l}"]
        if _best(nxt) == nb:  # n-stable
            return l, nb, [f"AIC-best n={nb} unchanged from l={l} to l={lags[pos + 1]}"]
    raise AssertionError("unreachable")


def _aic(e: _Engine, lags: list[int]) -> tuple[int, int, list[str]]:
    """Argmin AIC over the (l, n) grid."""
    last = lags[-1]
    best: tuple[float, int, int] | None = None
    for l in lags:
        for r in e.table(l, last if e.opts.windows == "paired" else l):
            if best is None or r.aic < best[0]:
                best = (r.aic, l, r.n)
    assert best is not None
    return best[1], best[2], ["argmin AIC over the (l, n) grid"]


def run_search(
    stats: cva.WindowStats,
    opts: SearchOptions,
    agent: str,
    names_u: list[str],
    names_y: list[str],
    episodes: EpisodeArrays | None = None,
) -> Identification:
    """The search of :func:`search` on checked arguments."""
    e = _Engine(stats, opts, agent, names_u, names_y)
    lags = _check_data(e, opts.lags())
    notes: list[str] = []
    if len(lags) < len(opts.lags()):
        notes.append(f"l limited to {lags[-1]} by the number of usable windows")
    if opts.n is not None and opts.n > e.top(lags[-1]):
        raise e.fail(f"n={opts.n} exceeds min(l(m+q), kq) = {e.top(lags[-1])} for l={lags[-1]}")
    if opts.n is not None:
        lags = [x for x in lags if e.top(x) >= opts.n]
    left_out: list[SearchRow] = []
    while True:  # a horizon whose covariance is singular ends the search below it
        e.recorded, e.notes = [], []
        try:
            l_sel, n_sel, why, fit, row, cf, searched = _select(e, lags, episodes, agent)
            break
        except _HorizonFailed as failed:
            lags = [x for x in lags if x < failed.l]
            if not lags:
                raise e.fail(failed.problem) from failed
            ws = failed.windows
            note = f"l >= {failed.l} left out: {failed.problem}; the search ends at l={lags[-1]}"
            left_out.append(
                SearchRow(
                    failed.l,
                    failed.k,
                    1,
                    float("nan"),
                    float("nan"),
                    None if ws is None else ws.count,
                    None if ws is None else ws.label,
                    note=note,
                )
            )
    notes += why
    notes += e.notes
    notes += [r.note for r in left_out if r.note is not None]
    rows: list[SearchRow] = []
    for key in e.recorded:
        for r in e.tables[key]:
            rows.append(
                SearchRow(
                    r.l,
                    r.k,
                    r.n,
                    r.log_det_R,
                    r.aic,
                    r.n_windows,
                    r.windows,
                    key == (l_sel, l_sel) and r.n == n_sel,
                )
            )
    at = sum(len(e.tables[key]) for key in e.recorded[:searched])
    rows[at:at] = left_out[::-1]  # the horizons left out after the search, before the refit
    ws = cf.windows
    ui, yi = e.layout.u_now(), e.layout.y_now()
    k_sel = opts.k_of(l_sel)
    skipped = stats.n_episode_windows(l_sel, k_sel) - stats.n_windows(l_sel, k_sel)
    return Identification(
        agent=agent,
        inputs=tuple(names_u),
        outputs=tuple(names_y),
        l=l_sel,
        k=k_sel,
        n=n_sel,
        A=fit.A,
        B=fit.B,
        C=fit.C,
        D=fit.D,
        noise_covariance=fit.R,
        log_det_R=row.log_det_R,
        aic=row.aic,
        n_samples=ws.count,
        windows=ws.label,
        canonical_correlations=cf.correlations.copy(),
        estimator=cf.state_matrix[:n_sel].copy(),
        past_mean=cf.past_mean.copy(),
        input_mean=ws.mean[ui].copy(),
        output_mean=ws.mean[yi].copy(),
        output_variance=np.diag(ws.cov)[yi].copy(),
        skipped_windows=int(skipped),
        search=tuple(rows),
        options=opts,
        notes=tuple(notes),
    )


def _select(
    e: _Engine, lags: list[int], episodes: EpisodeArrays | None, agent: str
) -> tuple[int, int, list[str], OrderFit, SearchRow, cva.CanonicalFit, int]:
    """The procedure's (l, n) on ``lags`` and its refit on all windows valid at that l.

    The last value is the number of tables the search itself recorded (the
    refit's table follows them in ``e.recorded`` when it is a new one).

    Raises
    ------
    _HorizonFailed
        A covariance the search needed is singular at some horizon.
    """
    opts = e.opts
    if opts.procedure == "paper" and opts.l_rule == "cv-1se":
        from .crossval import cv_select

        if episodes is None:
            raise OptionError(
                "l_rule",
                opts.l_rule,
                "a rule other than cv-1se",
                "l_rule cv-1se needs the statistics episode by episode (cvatool.ident.episodes)",
            )
        l_sel, n_sel, why = cv_select(
            episodes, agent, opts, lags, lambda lag: _best(e.table(lag, lag))
        )
    else:
        l_sel, n_sel, why = _aic(e, lags) if opts.procedure == "aic" else _paper(e, lags)
    searched = len(e.recorded)
    final = e.table(l_sel, l_sel)  # refit on all windows valid at the chosen l
    row = next((r for r in final if r.n == n_sel), None)
    if row is None:
        raise e.fail(f"the selected n={n_sel} is not computable on all windows valid at l={l_sel}")
    cf = e.canonical(l_sel, l_sel)
    try:
        fit = order_fit(cf, n_sel, e.m, e.q)
    except SingularCovarianceError as err:
        raise e.horizon_failed(l_sel, l_sel, err) from err
    return l_sel, n_sel, why, fit, row, cf, searched


def identify(
    u: ArrayLike,
    y: ArrayLike,
    episode: ArrayLike | None = None,
    options: SearchOptions | None = None,
    *,
    agent: str = "agent",
    inputs: Sequence[str] | None = None,
    outputs: Sequence[str] | None = None,
) -> Identification:
    """Identify one agent from in-memory arrays (one accumulation, then :func:`search`).

    Parameters
    ----------
    u : array_like, shape (T, m)
        Inputs.
    y : array_like, shape (T, q)
        Outputs; NaN = not observed.
    episode : array_like of int, shape (T,), optional
        Episode of each row (default: one episode).
    options : SearchOptions, optional
    agent, inputs, outputs
        The model's names (defaults ``agent``, ``u.0``, ..., ``y.agent.0``, ...).
    """
    opts = options or SearchOptions()
    ua = np.asarray(u, dtype=np.float64)
    ua = ua.reshape(ua.shape[0], -1)
    ya = np.asarray(y, dtype=np.float64)
    ya = ya.reshape(ya.shape[0], -1)
    ep = np.zeros(ya.shape[0], np.int64) if episode is None else np.asarray(episode)
    big_l, big_k = opts.horizons()
    stats = cva.accumulate([(ep, ua, ya)], big_l, big_k)
    return search(stats, opts, agent=agent, inputs=inputs, outputs=outputs)


def search(
    stats: cva.WindowStats,
    options: SearchOptions | None = None,
    *,
    agent: str = "agent",
    inputs: Sequence[str] | None = None,
    outputs: Sequence[str] | None = None,
    episodes: EpisodeArrays | None = None,
) -> Identification:
    """Run the l/n search on accumulated window statistics.

    Parameters
    ----------
    stats : WindowStats
        From :func:`cvatool.ident.cva.accumulate` with ``l_max, k_max`` at least
        ``options.horizons()``.
    options : SearchOptions, optional
    agent, inputs, outputs
        The names the model carries and error messages use (defaults ``agent``,
        ``u.0``, ..., ``y.<agent>.0``, ...).
    episodes : EpisodeArrays, optional
        The same windows episode by episode (:mod:`cvatool.ident.episodes`);
        needed by ``l_rule="cv-1se"`` (:mod:`cvatool.ident.crossval`).

    Returns
    -------
    Identification

    Raises
    ------
    cvatool.errors.IdentificationError
        Degenerate data: a constant feature, collinear inputs, too few
        windows, an agent never observed, a singular covariance.
    """
    opts = options or SearchOptions()
    big_l, big_k = opts.horizons()
    if stats.l_max < big_l or stats.k_max < big_k:
        raise OptionError(
            "options",
            f"l <= {big_l}, k <= {big_k}",
            f"within the statistics' l <= {stats.l_max}, k <= {stats.k_max}",
        )
    names_u = list(inputs) if inputs is not None else [f"u.{i}" for i in range(stats.m)]
    names_y = list(outputs) if outputs is not None else [f"y.{agent}.{i}" for i in range(stats.q)]
    if len(names_u) != stats.m or len(names_y) != stats.q:
        raise OptionError(
            "inputs",
            names_u,
            f"{stats.m} input and {stats.q} output names",
            f"{len(names_u)} inputs and {len(names_y)} outputs named for m={stats.m}, p={stats.q}",
        )
    with single_blas_thread():  # small matrices only: BLAS threads cost, never help
        return run_search(stats, opts, agent, names_u, names_y, episodes)

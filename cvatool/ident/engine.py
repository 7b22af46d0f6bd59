"""The search's working parts for one agent: memoised (l, window set) tables and data checks.

:class:`_Engine` computes and keeps the canonical fit and the rows of every
allowed n for a model l on the windows valid at a horizon lw;
:func:`_check_data` refuses degenerate data (a channel never finite, constant,
out of float64's range, collinear channels, too few windows) before any
search.  Internal to :mod:`cvatool.ident.procedure` (the l/n search) and
:mod:`cvatool.ident.profile` (the l diagnostic), which share these tables.
"""

from __future__ import annotations

import numpy as np

from ..errors import IdentificationError, SingularCovarianceError
from . import cva
from .aic import log_det_table, n_params, n_range
from .options import SearchOptions, SearchRow
from .windows import SPREAD_LIMIT

Table = list[SearchRow]


class _HorizonFailed(Exception):
    """A covariance is singular at horizon ``l``: the search must end below it (private)."""

    def __init__(self, l: int, k: int, problem: str, windows: cva.WindowSet | None) -> None:
        super().__init__(problem)
        self.l, self.k, self.problem, self.windows = l, k, problem, windows


def _need(l: int, k: int, m: int, q: int) -> int:
    """Fewest windows for l.

    More than the parameters of the largest order and the dimension of
    [p; f; future inputs] (so the covariances can be regular).
    """
    return max(n_params(n_range(l, k, m, q), q, m), l * (m + q) + k * (q + m)) + 1


class _Engine:
    """Memoised tables ``(l, window set) -> rows`` for one agent."""

    def __init__(
        self,
        stats: cva.WindowStats,
        opts: SearchOptions,
        agent: str,
        names_u: list[str],
        names_y: list[str],
    ) -> None:
        self.stats, self.opts, self.agent = stats, opts, agent
        self.names_u, self.names_y = names_u, names_y
        self.m, self.q = stats.m, stats.q
        self.layout = cva.Layout(stats.l_max, stats.m, stats.q)
        self.fits: dict[tuple[int, int], cva.CanonicalFit] = {}
        self.tables: dict[tuple[int, int], Table] = {}
        self.recorded: list[tuple[int, int]] = []
        self.notes: list[str] = []

    def fail(self, problem: str) -> IdentificationError:
        return IdentificationError(self.agent, problem)

    def wset(self, lw: int) -> cva.WindowSet:
        return self.stats.window_set(lw, self.opts.k_of(lw))

    def canonical(self, l: int, lw: int) -> cva.CanonicalFit:
        key = (l, lw)
        if key not in self.fits:
            try:
                self.fits[key] = cva.canonical_fit(
                    self.wset(lw),
                    self.layout,
                    l,
                    self.opts.k_of(l),
                    project=self.opts.future_inputs == "project" and self.m > 0,
                )
            except SingularCovarianceError as err:
                raise self.horizon_failed(l, lw, err) from err
        return self.fits[key]

    def horizon_failed(self, l: int, lw: int, err: SingularCovarianceError) -> _HorizonFailed:
        ws = self.wset(lw) if self.stats.n_windows(lw, self.opts.k_of(lw)) else None
        return _HorizonFailed(l, self.opts.k_of(l), f"{err} on the windows valid at l={lw}", ws)

    def table(self, l: int, lw: int) -> Table:
        """Rows of every allowed n for model l on the windows valid at lw."""
        key = (l, lw)
        if key not in self.tables:
            cf = self.canonical(l, lw)
            k = self.opts.k_of(l)
            top = n_range(l, k, self.m, self.q)
            ns = [self.opts.n] if self.opts.n is not None else list(range(1, top + 1))
            ns = [n for n in ns if n <= top]
            try:
                found, bad = log_det_table(cf, ns, self.m, self.q)
            except SingularCovarianceError as err:
                raise self.horizon_failed(l, lw, err) from err
            if bad is not None:
                self.notes.append(
                    f"n >= {bad} left out at l={l} on the windows valid at "
                    f"l={lw}: mu_{bad}(t) is collinear with u(t) and the "
                    "previous states"
                )
            if not found:
                raise self.fail(f"no order is computable at l={l} on the windows valid at l={lw}")
            rows = [
                SearchRow(l, k, n, logdet, aic, cf.windows.count, cf.windows.label)
                for n, logdet, aic in found
            ]
            self.tables[key] = rows
        if key not in self.recorded:
            self.recorded.append(key)
        return self.tables[key]

    def top(self, l: int) -> int:
        return n_range(l, self.opts.k_of(l), self.m, self.q)


def _best(t: Table) -> int:
    """AIC-best n of a table (the smallest n on ties)."""
    return t[int(np.argmin([r.aic for r in t]))].n


def _min_aic(t: Table) -> float:
    return min(r.aic for r in t)


def _check_data(e: _Engine, lags: list[int]) -> list[int]:
    """Degenerate-data checks on the windows valid at l = min(lags); the usable lags."""
    st, opts, m, q = e.stats, e.opts, e.m, e.q
    l0 = lags[0]
    for names, offset, kind in ((e.names_u, 0, "input"), (e.names_y, m, "feature")):
        for j, name in enumerate(names):
            if st.low[offset + j] == np.inf:  # (NaN: the range was not recorded)
                raise e.fail(f"{kind} {name} is never finite (every value is NaN or missing)")
    if st.n_windows(l0, opts.k_of(l0)) == 0:
        raise e.fail(
            "agent never observed in a complete window "
            f"(no {l0 + opts.k_of(l0)} consecutive finite rows in one episode)"
        )
    ws = e.wset(l0)
    var = np.diag(ws.cov)
    for names, idx, kind in (
        (e.names_y, e.layout.y_now(), "feature"),
        (e.names_u, e.layout.u_now(), "input"),
    ):
        for channel, (name, i) in enumerate(zip(names, idx, strict=True)):
            _check_scale(e, kind, name, channel + (e.m if kind == "feature" else 0), var[i])
            if var[i] <= (1e-10 * abs(ws.mean[i])) ** 2:
                raise e.fail(f"{kind} {name} is constant over the usable windows")
        _check_collinear(e, names, idx, ws, "inputs" if kind == "input" else "features")
    usable: list[int] = []
    for l in lags:
        k = opts.k_of(l)
        count, need = st.n_windows(l, k), _need(l, k, m, q)
        if count < need:
            if not usable:
                raise e.fail(f"only {count} usable windows, need at least {need} for l={l}")
            break
        usable.append(l)
    return usable


def _check_scale(e: _Engine, kind: str, name: str, channel: int, var: float) -> None:
    """A channel whose spread overflows or underflows float64 moments is an error, not a model.

    CVA is scale-free in exact arithmetic (the canonical correlations do not
    change when a channel is rescaled); in float64 the covariances hold
    squares of the spread, so spreads outside ``[1/SPREAD_LIMIT,
    SPREAD_LIMIT]`` cannot be computed with (docs/contract.md, section 1).
    """
    low, high = float(e.stats.low[channel]), float(e.stats.high[channel])
    with np.errstate(over="ignore", invalid="ignore"):
        spread = high - low
    spread = 0.0 if np.isnan(spread) else spread  # the range was not recorded: the variance only
    if not np.isfinite(var) or not spread <= SPREAD_LIMIT:
        raise e.fail(
            f"{kind} {name} spans {low:.3g} to {high:.3g}: too large for float64 "
            f"moments (squares overflow; a spread up to {SPREAD_LIMIT:.0e} is "
            "supported): rescale it, e.g. change its units"
        )
    if 0.0 < spread < 1.0 / SPREAD_LIMIT:
        raise e.fail(
            f"{kind} {name} varies by only {spread:.3g}: too little for float64 "
            f"moments (squares underflow; a spread of at least {1 / SPREAD_LIMIT:.0e} "
            "is needed): rescale it, e.g. change its units"
        )


def _check_collinear(
    e: _Engine, names: list[str], idx: list[int], ws: cva.WindowSet, kind: str
) -> None:
    if len(idx) < 2:
        return
    c = ws.cov[np.ix_(idx, idx)]
    sd = np.sqrt(np.diag(c))
    corr = c / np.outer(sd, sd)
    for i in range(len(idx)):
        for j in range(i + 1, len(idx)):
            if abs(corr[i, j]) > 1.0 - 1e-10:
                raise e.fail(
                    f"{kind} {names[i]} and {names[j]} are collinear over the usable windows"
                )
    w = np.linalg.eigvalsh(corr)
    if w[0] < 1e-10 * w[-1]:
        raise e.fail(f"{kind} {', '.join(names)} are linearly dependent over the usable windows")

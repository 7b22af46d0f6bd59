"""The options of the l/n search and the rows of its table (paper Tables 1-2)."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Literal

from ..errors import OptionError


@dataclass(frozen=True)
class SearchOptions:
    """Options of the l/n search (docs/notes.md, notes 3, 4, 9, 11, 12).

    Attributes
    ----------
    procedure : {"paper", "aic"}
        ``paper``: the paper's step 2 for l = 1, 2, ...; ``aic``: argmin AIC
        over the whole (l, n) grid.
    l_rule : {"smallest-sufficient", "min-aic", "n-stable", "cv-1se"}
        Step 2(b) of the paper procedure.  ``smallest-sufficient`` (note 12):
        go on while the AIC-best n sits at the top of its range, then take the
        smallest l whose range holds that n, with its AIC-best n.  ``min-aic``
        (literal): go on while the minimum AIC over n falls, then keep the
        previous l.  ``n-stable`` (ours): stop at the first l whose AIC-best n
        equals that of l + 1.  ``cv-1se`` replaces step 2 (no threshold): the
        held-out one-step error of leave-one-episode-out cross-validation,
        with the one-standard-error rule (:mod:`cvatool.ident.crossval`; it
        needs at least 2 episodes).
    threshold : float
        Step 2(a): stop at the first l where some n has log|R| below it, taking
        the smallest such n (note 4).  In the units of y.
    windows : {"paired", "per-l"}
        ``paired`` (note 11): search step l sees l and l + 1 on the windows
        valid at l + 1 (the aic grid: all l on those valid at l_max); the chosen
        model is refitted on all windows valid at its l.  ``per-l``: each l on
        its own windows.
    future_inputs : {"project", "keep"}
        Condition p and f on the future inputs before the SVD (note 9,
        default) or keep the paper's text literally.
    l_max : int
        Largest l searched.
    l, n, k : int or None
        Fix l and/or n; k (default: k = l, note 3).
    """

    procedure: Literal["paper", "aic"] = "paper"
    l_rule: Literal["smallest-sufficient", "min-aic", "n-stable", "cv-1se"] = "smallest-sufficient"
    threshold: float = 0.0
    windows: Literal["paired", "per-l"] = "paired"
    future_inputs: Literal["project", "keep"] = "project"
    l_max: int = 6
    l: int | None = None
    n: int | None = None
    k: int | None = None

    def __post_init__(self) -> None:
        """Check the option values (:class:`~cvatool.errors.OptionError` on a bad one)."""
        allowed = {
            "procedure": ("paper", "aic"),
            "l_rule": ("smallest-sufficient", "min-aic", "n-stable", "cv-1se"),
            "windows": ("paired", "per-l"),
            "future_inputs": ("project", "keep"),
        }
        for key, values in allowed.items():
            if getattr(self, key) not in values:
                raise OptionError(key, getattr(self, key), values)
        for key in ("l_max", "l", "n", "k"):
            v = getattr(self, key)
            if v is not None and (not isinstance(v, int) or v < 1):
                raise OptionError(key, v, "a positive integer")

    def lags(self) -> list[int]:
        """The l values searched."""
        return [self.l] if self.l is not None else list(range(1, self.l_max + 1))

    def k_of(self, l: int) -> int:
        """The future horizon used with past horizon l."""
        return self.k if self.k is not None else l

    def horizons(self) -> tuple[int, int]:
        """``(l_max, k_max)`` the accumulation needs."""
        top = max(self.lags())
        return top, self.k_of(top)

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe form."""
        return asdict(self)


@dataclass(frozen=True)
class SearchRow:
    """One row of the search table (paper Tables 1-2).

    Attributes
    ----------
    l, k, n : int
        Horizons and order.
    log_det_R, aic : float
        log|R| and AIC of Eq. 6 for this (l, n).
    n_windows : int or None
        The windows N' it was computed on (None: not recorded in a model file).
    windows : str or None
        Which window set (``valid@l=<l'>``; None: not recorded).
    selected : bool
        The chosen model (the paper's ``*``).
    note : str or None
        Why this horizon has no figures (``log_det_R`` and ``aic`` NaN): a
        covariance singular at this l ended the search there.
    """

    l: int
    k: int
    n: int
    log_det_R: float
    aic: float
    n_windows: int | None = None
    windows: str | None = None
    selected: bool = False
    note: str | None = None

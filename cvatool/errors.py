"""Errors cvatool raises on purpose: every class is here, under :class:`CvatoolError`.

Every error derives from :class:`CvatoolError` and from the builtin it narrows,
and builds its message from the facts.  The library never prints and never
exits, and its messages name its own parameters, never command-line flags.
The CLI turns a ``CvatoolError`` into one line ``cvatool: error: <message>``
on stderr and exit code 1, and an :class:`OptionError` into a usage error
(exit code 2) naming the flag that its ``name`` stands for.
"""

from __future__ import annotations

from collections.abc import Collection
from pathlib import Path
from typing import Any

__all__ = [
    "CvatoolError",
    "IdentificationError",
    "InvalidActionError",
    "LogError",
    "MappingError",
    "ModelError",
    "NotFittedError",
    "OptionError",
    "PrototypeError",
    "SettingsError",
    "SingularCovarianceError",
    "UnmappedLogError",
]


class CvatoolError(Exception):
    """Base of every error cvatool raises on purpose."""


class LogError(CvatoolError, ValueError):
    """A log file cannot be read, or does not follow the log contract."""

    def __init__(self, path: str | Path, problem: str) -> None:
        self.path = str(path)
        self.problem = problem
        super().__init__(f"{path}: {problem}")

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self), (self.path, self.problem))


class ModelError(CvatoolError, ValueError):
    """A model or Q-table file is unreadable, of another contract version, or inconsistent."""

    def __init__(self, path: str | Path, problem: str) -> None:
        self.path = str(path)
        self.problem = problem
        super().__init__(f"{path}: {problem}")

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self), (self.path, self.problem))


class IdentificationError(CvatoolError, ValueError):
    """One agent cannot be identified from the data (degenerate or too little data)."""

    def __init__(self, agent: str, problem: str) -> None:
        self.agent = agent
        self.problem = problem
        super().__init__(f"agent {agent!r}: {problem}")

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self), (self.agent, self.problem))


class OptionError(CvatoolError, ValueError):
    """A value given for an option (a parameter of the library) is not allowed.

    Parameters
    ----------
    name : str
        The library's name of the option (``"task"``, ``"l_max"``); the CLI
        maps it to its flag.
    value : object
        The value given.
    allowed : collection or str
        The allowed values, or a phrase saying what is allowed
        (``"a positive integer"``).
    problem : str, optional
        The whole problem, when "value is not allowed" does not say it.

    Examples
    --------
    >>> str(OptionError("task", "dribble", ("shoot", "pass")))
    "task: 'dribble' is not one of shoot, pass"
    """

    def __init__(
        self, name: str, value: Any, allowed: Collection[Any] | str, problem: str | None = None
    ) -> None:
        self.name = name
        self.value = value
        self.allowed = allowed
        if problem is None:
            if isinstance(allowed, str):
                problem = f"{value!r} is not {allowed}"
            else:
                problem = f"{value!r} is not one of {', '.join(map(str, allowed))}"
        self.problem = problem
        super().__init__(f"{name}: {problem}")

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self), (self.name, self.value, self.allowed, self.problem))


class SettingsError(OptionError):
    """A simulator setting key or value (``key=value``) is invalid.

    A bad value of the option ``overrides`` (the settings given as
    ``key=value``), so the CLI reports it as a usage error of ``--set``; its
    message is the problem alone.

    Examples
    --------
    >>> err = SettingsError("setting dt must be > 0, got -1.0")
    >>> str(err), err.name
    ('setting dt must be > 0, got -1.0', 'overrides')
    """

    def __init__(self, problem: str) -> None:
        super().__init__("overrides", None, "a valid key=value setting", problem)
        self.args = (problem,)

    def __str__(self) -> str:
        return self.problem

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self), (self.problem,))


class DependencyError(CvatoolError, ImportError):
    """An optional dependency (a package extra) is not installed.

    Examples
    --------
    >>> str(DependencyError("minari", "cvatool[minari]"))
    "minari is not installed (pip install 'cvatool[minari]')"
    """

    def __init__(self, package: str, extra: str) -> None:
        self.package = package
        self.extra = extra
        super().__init__(f"{package} is not installed (pip install '{extra}')")

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self), (self.package, self.extra))


class NotFittedError(CvatoolError, ValueError, AttributeError):
    """An estimator was used before ``fit``."""


class SingularCovarianceError(CvatoolError, ValueError):
    """A covariance matrix that must be regular is (numerically) singular.

    The identification engine turns it into an :class:`IdentificationError`
    naming the agent.

    Attributes
    ----------
    what : str
        Which matrix.
    rank : int
        Numerical rank found.
    size : int
        Order of the matrix.
    """

    def __init__(self, what: str, rank: int, size: int) -> None:
        self.what = what
        self.rank = rank
        self.size = size
        super().__init__(f"{what} is singular (numerical rank {rank} of {size})")

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self), (self.what, self.rank, self.size))


class PrototypeError(CvatoolError, ValueError):
    """A prototype file cannot be read or holds an invalid prototype."""

    def __init__(self, path: str | Path, problem: str) -> None:
        self.path = str(path)
        self.problem = problem
        super().__init__(f"{path}: {problem}")

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self), (self.path, self.problem))


class InvalidActionError(CvatoolError, ValueError):
    """An action is not one of the 7 (for example the command ``(v, phi) = (0, 1)``)."""


class UnmappedLogError(LogError):
    """A foreign log (a ROS bag, another writer's MCAP) was read without a column mapping."""


class MappingError(CvatoolError, ValueError):
    """A column mapping (COLUMN=TOPIC:FIELD pairs, or a mapping file) or time option is invalid."""

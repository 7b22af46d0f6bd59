"""Errors cvatool raises on purpose.

Every error derives from :class:`CvatoolError` and from the builtin it narrows,
and builds its message from the facts.  The library never prints and never
exits; the CLI turns a ``CvatoolError`` into one line
``cvatool: error: <message>`` on stderr and exit code 1.
"""

from __future__ import annotations

from pathlib import Path


class CvatoolError(Exception):
    """Base of every error cvatool raises on purpose."""


class LogError(CvatoolError, ValueError):
    """A log file cannot be read, or does not follow the log contract."""

    def __init__(self, path: str | Path, problem: str) -> None:
        self.path = str(path)
        self.problem = problem
        super().__init__(f"{path}: {problem}")


class ModelError(CvatoolError, ValueError):
    """A model file is missing keys, has the wrong contract version, or is inconsistent."""

    def __init__(self, path: str | Path, problem: str) -> None:
        self.path = str(path)
        self.problem = problem
        super().__init__(f"{path}: {problem}")


class IdentificationError(CvatoolError, ValueError):
    """One agent cannot be identified from the data (degenerate or too little data)."""

    def __init__(self, agent: str, problem: str) -> None:
        self.agent = agent
        self.problem = problem
        super().__init__(f"agent {agent!r}: {problem}")


class SettingsError(CvatoolError, ValueError):
    """A settings key or value (for example ``--set key=value``) is invalid."""


class NotFittedError(CvatoolError, ValueError, AttributeError):
    """An estimator was used before ``fit``."""

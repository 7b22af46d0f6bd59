"""Which message field of a foreign log (a ROS bag, another writer's MCAP) fills which column.

A :class:`Mapping` is what ``--map COLUMN=TOPIC:FIELD`` (repeated) and
``--map-file FILE.toml`` say, with the time options of the aligner
(:mod:`cvatool.io.foreign`): the stamp source, the grid (a rate or a clock
topic), the largest age of a held value, and the gap that starts a new
episode.  It is validated when built; the defaults live here.

The TOML form::

    stamp = "header"          # or "log"
    rate = 10.0               # Hz; or  clock = "/camera/image_raw"
    max_age = 0.15            # s (default: 1.5 grid periods)
    gap = 2.0                 # s (default: 1 s or 10 grid periods, the longer)

    [map]
    "u.v" = "/cmd_vel:twist.linear.x"
    "y.ball.xc" = "/ball:point.x"

Examples
--------
>>> m = Mapping.parse(["u.v=/cmd_vel:twist.linear.x", "y.ball.xc=/ball:point.x"], rate=10)
>>> m.topics
('/cmd_vel', '/ball')
>>> m.columns[0].path
('twist', 'linear', 'x')
>>> parse_field("position[2]")
('position', 2)
"""

from __future__ import annotations

import math
import re
import tomllib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

from ..contract import INPUT_RE, OUTPUT_RE
from ..errors import MappingError

__all__ = [
    "DEFAULT_GAP_PERIODS",
    "DEFAULT_MAX_AGE_PERIODS",
    "MIN_DEFAULT_GAP_S",
    "ColumnSource",
    "Mapping",
    "Stamp",
    "parse_field",
    "parse_pair",
]

Stamp = Literal["header", "log"]
FieldPath = tuple[str | int, ...]

DEFAULT_MAX_AGE_PERIODS = 1.5
"""Default ``max_age``: a held value older than this many grid periods is not observed."""
DEFAULT_GAP_PERIODS = 10.0
"""Default ``gap``, in grid periods (but at least :data:`MIN_DEFAULT_GAP_S`)."""
MIN_DEFAULT_GAP_S = 1.0
"""The shortest default ``gap``, in seconds."""

SPECIAL_TARGETS = ("reward", "done", "truncated", "episode")
_TRUTH_RE = re.compile(r"^truth\.([A-Za-z0-9_]+)\.([A-Za-z0-9_]+)$")
_SEGMENT_RE = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)$")
_INDEX_RE = re.compile(r"\[(\d+)\]")
_MAP_FILE_KEYS = frozenset({"map", "stamp", "rate", "clock", "max_age", "gap"})


def parse_field(text: str) -> FieldPath:
    """Split a field path such as ``twist.linear.x`` or ``poses[0].position.x`` into steps.

    Parameters
    ----------
    text : str
        Dotted names, each optionally followed by ``[i]`` array indices.

    Returns
    -------
    tuple of str and int
        Names and indices in order.

    Raises
    ------
    MappingError
        An empty path, an empty segment, or a segment that is not ``name[i]...``.
    """
    if not text:
        raise MappingError("empty field path")
    steps: list[str | int] = []
    for segment in text.split("."):
        m = _SEGMENT_RE.match(segment)
        if m is None:
            raise MappingError(
                f"bad field path {text!r}: {segment!r} is not a name with optional [i] indices"
            )
        steps.append(m.group(1))
        steps.extend(int(i) for i in _INDEX_RE.findall(m.group(2)))
    return tuple(steps)


def format_field(path: FieldPath) -> str:
    """The text form of a parsed field path (inverse of :func:`parse_field`)."""
    out = ""
    for step in path:
        out += f"[{step}]" if isinstance(step, int) else (f".{step}" if out else step)
    return out


def check_column(name: str) -> None:
    """Raise :class:`MappingError` unless ``name`` is a column a mapping may fill.

    Allowed: ``u.<name>``, ``y.<agent>.<name>``, ``truth.<object>.<name>``,
    ``reward``, ``done``, ``truncated`` and ``episode`` (``timestamp`` is the
    grid's own).
    """
    if INPUT_RE.match(name) or OUTPUT_RE.match(name) or _TRUTH_RE.match(name):
        return
    if name in SPECIAL_TARGETS:
        return
    raise MappingError(
        f"column {name!r} is not in the contract's form "
        "(u.NAME, y.AGENT.NAME, truth.OBJECT.NAME, reward, done, truncated or episode; "
        "names of letters, digits and _)"
    )


@dataclass(frozen=True)
class ColumnSource:
    """One mapped column: the contract column and the message field that fills it.

    Attributes
    ----------
    column : str
        The contract column (``u.v``, ``y.ball.xc``, ``reward``, ...).
    topic : str
        The topic, as ROS prints it (``/cmd_vel``).
    field : str
        The field path as written (``twist.linear.x``, ``position[2]``).
    """

    column: str
    topic: str
    field: str

    def __post_init__(self) -> None:
        check_column(self.column)
        if not self.topic:
            raise MappingError(f"{self.column}: empty topic")
        parse_field(self.field)

    @property
    def path(self) -> FieldPath:
        """The parsed field path."""
        return parse_field(self.field)

    def __str__(self) -> str:
        return f"{self.column}={self.topic}:{self.field}"


def parse_pair(text: str) -> ColumnSource:
    """Parse one ``COLUMN=TOPIC:FIELD``.

    Raises
    ------
    MappingError
        No ``=``, no ``:`` after the topic, or a bad column or field.
    """
    column, eq, rest = text.partition("=")
    topic, colon, path = rest.rpartition(":")
    if not eq or not colon:
        raise MappingError(f"{text!r} is not COLUMN=TOPIC:FIELD (e.g. u.v=/cmd_vel:twist.linear.x)")
    return ColumnSource(column.strip(), topic.strip(), path.strip())


def _positive(name: str, value: float | None) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise MappingError(f"{name} must be a number of seconds or hertz, not {value!r}")
    v = float(value)
    if not math.isfinite(v) or v <= 0:
        raise MappingError(f"{name} must be positive and finite, not {value!r}")
    return v


@dataclass(frozen=True)
class Mapping:
    """Columns from message fields, and how their times are put on one grid.

    Attributes
    ----------
    columns : tuple of ColumnSource
        At least one; each column once.
    stamp : {"header", "log"}
        ``header``: a message's ``header.stamp`` where its type has one (else
        its log time); ``log``: the recorder's log time (MCAP ``log_time``).
    rate : float or None
        Grid rate in Hz: ticks ``start + i / rate`` in each episode.
    clock : str or None
        Or one tick per message of this topic.  With neither ``rate`` nor
        ``clock``, the clock is the topic of the first mapped output
        (``y.*``), or of the first column when there is no output.
    max_age : float or None
        Seconds: a held value older than this at a tick is not observed
        (NaN).  Default (None): 1.5 grid periods.
    gap : float or None
        Seconds without a message on any mapped topic that start a new
        episode.  Default (None): 10 grid periods, at least 1 s.
    """

    columns: tuple[ColumnSource, ...]
    stamp: Stamp = "header"
    rate: float | None = None
    clock: str | None = None
    max_age: float | None = None
    gap: float | None = None
    source: str | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        cols = tuple(self.columns)
        object.__setattr__(self, "columns", cols)
        if not cols:
            raise MappingError("no column is mapped (give COLUMN=TOPIC:FIELD pairs)")
        for c in cols:
            if not isinstance(c, ColumnSource):
                raise MappingError(f"not a ColumnSource: {c!r}")
        seen: set[str] = set()
        for c in cols:
            if c.column in seen:
                raise MappingError(f"column {c.column!r} is mapped twice")
            seen.add(c.column)
        if not any(c.column not in SPECIAL_TARGETS for c in cols):
            raise MappingError("map at least one u.* or y.* column")
        if self.stamp not in ("header", "log"):
            raise MappingError(f"stamp must be 'header' or 'log', not {self.stamp!r}")
        object.__setattr__(self, "rate", _positive("rate", self.rate))
        object.__setattr__(self, "max_age", _positive("max_age", self.max_age))
        object.__setattr__(self, "gap", _positive("gap", self.gap))
        if self.rate is not None and self.clock is not None:
            raise MappingError("give either a rate or a clock topic, not both")
        if self.clock is not None and (not isinstance(self.clock, str) or not self.clock):
            raise MappingError(f"clock must be a topic name, not {self.clock!r}")

    # -- building --------------------------------------------------------------------------

    @classmethod
    def parse(
        cls,
        pairs: Iterable[str],
        *,
        stamp: Stamp = "header",
        rate: float | None = None,
        clock: str | None = None,
        max_age: float | None = None,
        gap: float | None = None,
    ) -> Mapping:
        """Build a mapping from ``COLUMN=TOPIC:FIELD`` strings and the time options.

        Raises
        ------
        MappingError
            Any malformed pair or option.
        """
        columns = tuple(parse_pair(p) for p in pairs)
        return cls(columns, stamp=stamp, rate=rate, clock=clock, max_age=max_age, gap=gap)

    @classmethod
    def from_toml(cls, path: str | Path) -> Mapping:
        """Read a mapping file (see the module docstring for its form).

        Raises
        ------
        MappingError
            The file is missing, not TOML, or holds unknown keys or bad values;
            the message starts with the file name.
        """
        source = str(path)
        try:
            doc = tomllib.loads(Path(path).read_text(encoding="utf-8"))
        except FileNotFoundError as err:
            raise MappingError(f"{source}: no such file") from err
        except (OSError, UnicodeDecodeError) as err:
            raise MappingError(f"{source}: cannot read: {err}") from err
        except tomllib.TOMLDecodeError as err:
            raise MappingError(f"{source}: not valid TOML: {err}") from err
        try:
            return cls._from_doc(doc, source)
        except MappingError as err:
            raise MappingError(f"{source}: {err}") from err

    @classmethod
    def _from_doc(cls, doc: dict[str, Any], source: str) -> Mapping:
        unknown = sorted(set(doc) - _MAP_FILE_KEYS)
        if unknown:
            raise MappingError(
                f"unknown key {unknown[0]!r} (known: {', '.join(sorted(_MAP_FILE_KEYS))})"
            )
        table = doc.get("map", {})
        if not isinstance(table, dict):
            raise MappingError('[map] must be a table of "COLUMN" = "TOPIC:FIELD"')
        pairs = []
        for column, spec in table.items():
            if not isinstance(spec, str):
                raise MappingError(f'map.{column}: give "TOPIC:FIELD" as a string')
            pairs.append(f"{column}={spec}")
        clock = doc.get("clock")
        stamp = doc.get("stamp", "header")
        if clock is not None and not isinstance(clock, str):
            raise MappingError(f"clock must be a topic name, not {clock!r}")
        return replace(
            cls.parse(
                pairs,
                stamp=stamp,
                rate=doc.get("rate"),
                clock=clock,
                max_age=doc.get("max_age"),
                gap=doc.get("gap"),
            ),
            source=source,
        )

    def merged(
        self,
        pairs: Sequence[str] = (),
        *,
        stamp: Stamp | None = None,
        rate: float | None = None,
        clock: str | None = None,
        max_age: float | None = None,
        gap: float | None = None,
    ) -> Mapping:
        """Return the mapping with command-line values over it (a pair replaces its column).

        A ``rate`` given here drops the file's ``clock`` and the other way round.
        """
        extra = [parse_pair(p) for p in pairs]
        replaced = {c.column for c in extra}
        cols = tuple(c for c in self.columns if c.column not in replaced) + tuple(extra)
        new_rate, new_clock = self.rate, self.clock
        if rate is not None:
            new_rate, new_clock = rate, None
        if clock is not None:
            new_rate, new_clock = None, clock
        return Mapping(
            cols,
            stamp=stamp or self.stamp,
            rate=new_rate,
            clock=new_clock,
            max_age=max_age if max_age is not None else self.max_age,
            gap=gap if gap is not None else self.gap,
            source=self.source,
        )

    # -- reading ---------------------------------------------------------------------------

    @property
    def topics(self) -> tuple[str, ...]:
        """The mapped topics in first-mention order (the clock topic included)."""
        names = dict.fromkeys(c.topic for c in self.columns)
        if self.clock is not None:
            names.setdefault(self.clock, None)
        return tuple(names)

    @property
    def clock_topic(self) -> str | None:
        """The topic that ticks the grid: ``clock``, or the default one when no rate is given."""
        if self.rate is not None:
            return None
        if self.clock is not None:
            return self.clock
        outputs = [c for c in self.columns if OUTPUT_RE.match(c.column)]
        return (outputs or list(self.columns))[0].topic

    def max_age_s(self, period_s: float) -> float:
        """The max age in seconds for a grid of this period."""
        return self.max_age if self.max_age is not None else DEFAULT_MAX_AGE_PERIODS * period_s

    def gap_s(self, period_s: float) -> float:
        """The episode gap in seconds for a grid of this period."""
        if self.gap is not None:
            return self.gap
        return max(MIN_DEFAULT_GAP_S, DEFAULT_GAP_PERIODS * period_s)

    def column(self, name: str) -> ColumnSource | None:
        """The source of one column, or None if it is not mapped."""
        return next((c for c in self.columns if c.column == name), None)

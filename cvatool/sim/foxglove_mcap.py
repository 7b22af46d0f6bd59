"""A sim log's Foxglove topics in its MCAP file: the options and the extra channels.

::

    from cvatool import io
    from cvatool.sim.foxglove_mcap import foxglove_channels
    io.write_log(log, "run.mcap", extra_channels=foxglove_channels(log, render=["camera"]))

The messages are :class:`~cvatool.sim.foxglove_log.LogEncoder`'s, made a block
of rows at a time as the MCAP writer asks for them (docs/DESIGN.md, MCAP form).
"""

from __future__ import annotations

import json
import threading
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from ..errors import LogError, OptionError
from ..io._pool import POOL
from . import foxglove as fx
from .foxglove_log import Block, LogEncoder, check_render
from .log_keys import SETTINGS_KEY
from .settings import Settings

if TYPE_CHECKING:
    from ..contract import Log
    from ..io import ExtraChannel

__all__ = ["check_output", "foxglove_channels", "rewrite_channels", "sim_settings"]


def check_output(output_format: str, *, foxglove: bool | None, render: Sequence[str] = ()) -> bool:
    """Check the Foxglove options against the output format; whether to write the topics.

    Parameters
    ----------
    output_format : str
        ``"mcap"`` or ``"parquet"`` (:func:`cvatool.io.write_log_format`).
    foxglove : bool or None
        Foxglove topics asked for (True), refused (False) or not said (None: the
        default, with an MCAP output; a Parquet output holds only the columns).
    render : sequence of str
        Render modes asked for; pictures are Foxglove topics, so they imply them.

    Returns
    -------
    bool
        Whether the log gets Foxglove topics.

    Raises
    ------
    OptionError
        An unknown render mode; rendering with ``foxglove=False``; Foxglove
        topics or pictures for a Parquet output.
    """
    modes = check_render(render)
    if modes and foxglove is False:
        raise OptionError(
            "foxglove",
            False,
            "True when rendering",
            "rendered images are Foxglove topics: they cannot go without them",
        )
    if foxglove is None and not modes:
        return output_format == "mcap"
    wanted = bool(foxglove) or bool(modes)
    if wanted and output_format != "mcap":
        name, what = ("render", "rendered images") if modes else ("foxglove", "Foxglove topics")
        raise OptionError(
            name,
            True,
            "an MCAP output",
            f"{what} need an .mcap output; {output_format} holds only the log's columns",
        )
    return wanted


def rewrite_channels(log: Log, output_format: str, *, foxglove: bool | None) -> list[ExtraChannel]:
    """The Foxglove topics a log gets when it is written again (``cvatool convert``).

    A simulator log (one with ``cvatool.sim.settings``) written to MCAP gets
    its topics rebuilt from its columns, as ``sim`` writes them (not its
    rendered pictures); any other log gets none unless ``foxglove`` is True.

    Parameters
    ----------
    log : Log
    output_format : str
        ``"mcap"`` or ``"parquet"``.
    foxglove : bool or None
        True: the topics are required; False: none; None: a simulator log's, in MCAP.

    Raises
    ------
    OptionError
        ``foxglove=True`` with a Parquet output.
    LogError
        ``foxglove=True`` for a log that is not a simulator's.
    """
    if not check_output(output_format, foxglove=foxglove):
        return []
    if foxglove is None and SETTINGS_KEY not in log.metadata:
        return []
    return foxglove_channels(log)


def sim_settings(log: Log) -> Settings:
    """The simulator's settings a sim log was made with (its ``cvatool.sim.settings``).

    Raises
    ------
    LogError
        A log without them (not written by the simulator), or unreadable ones.
    """
    text = log.metadata.get(SETTINGS_KEY)
    if text is None:
        raise LogError(
            log.source,
            f"no {SETTINGS_KEY} metadata: Foxglove topics are drawn from a simulator log",
        )
    try:
        return Settings.from_dict(json.loads(text))
    except (ValueError, TypeError, KeyError) as err:
        raise LogError(log.source, f"bad cvatool.sim.settings metadata: {err}") from None


def foxglove_channels(
    log: Log, *, render: Sequence[str] = (), settings: Settings | None = None
) -> list[ExtraChannel]:
    """A sim log's Foxglove topics, as MCAP extra channels for :func:`cvatool.io.write_log`.

    ``/camera/calibration``, ``/camera/annotations`` and, with the ``truth.*``
    columns, ``/scene``, ``/tf`` (the poses) and ``/tf_static`` (the camera's
    mount), plus one picture topic per
    ``render`` mode (:data:`RENDER_MODES`).  Messages are encoded a block of
    rows at a time, as the writer asks for them; the schemas are Foxglove's
    (:func:`cvatool.sim.foxglove.schema_bytes`).

    Parameters
    ----------
    log : Log
        A simulator log (:func:`cvatool.sim.run`, or one read back).
    render : sequence of str
        Render modes: ``"camera"``, ``"top"``.
    settings : Settings, optional
        Default: :func:`sim_settings` of the log.

    Raises
    ------
    OptionError
        An unknown render mode.
    LogError
        No simulator settings in the log, or rendering without its truth columns.
    """
    from ..io import ExtraChannel

    modes = check_render(render)
    s = settings if settings is not None else sim_settings(log)
    table = log.table
    try:
        encoder = LogEncoder([str(c) for c in table.columns], s, render=modes)
    except ValueError as err:
        raise LogError(log.source, str(err)) from None
    columns = {
        c: table[c].to_numpy()
        for c in table.columns
        if c in ("timestamp", "episode") or c in encoder.features or str(c).startswith("truth.")
    }
    if "timestamp" not in columns:
        raise LogError(log.source, "Foxglove topics need the log's timestamps")
    cache = _BlockCache(encoder, columns)
    return [
        ExtraChannel(topic, schema, fx.schema_bytes(schema), messages=cache.topic(topic))
        for topic, schema in encoder.topics.items()
    ]


class _BlockCache:
    """Encodes each block once for all topics; each topic's channel takes its part."""

    def __init__(self, encoder: LogEncoder, columns: Mapping[str, Any]) -> None:
        self.encoder, self.columns = encoder, columns
        self.key: tuple[int, int] | None = None
        self.blocks: dict[str, Block] = {}
        self.lock = threading.Lock()  # the writer asks for the topics from worker threads

    def topic(self, topic: str) -> Callable[[int, int], pa.Array]:
        def messages(start: int, stop: int) -> pa.Array:
            with self.lock:
                if self.key != (start, stop):
                    self.blocks = {}  # let the previous block go before encoding the next
                    self.blocks = self.encoder.encode(self.columns, start, stop)
                    self.key = (start, stop)
                block = self.blocks[topic]
            if len(block.rows) == stop - start:
                return block.messages
            # one entry per row, null where the row has no message (a take with null indices)
            where = np.full(stop - start, -1, dtype=np.int64)
            where[block.rows] = np.arange(len(block.rows))
            return pc.take(block.messages, pa.array(where, mask=where < 0), memory_pool=POOL)

        return messages

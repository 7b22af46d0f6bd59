"""Telling a foreign log from a contract one by its first bytes, its folder or its channels.

No decoding happens here (and rosbags is not imported): a ROS 1 bag starts
``#ROSBAG V2.0``, a rosbag2 ``.db3`` is SQLite, a rosbag2 folder has a
``metadata.yaml``, a ROS 2 MCAP has the profile ``ros2`` in its Header
record, and a contract MCAP has a JSON channel ``/cmd``, ``/obs/<agent>`` or
``/reward``.
"""

from __future__ import annotations

import struct
from pathlib import Path
from typing import IO, Any

from . import _detect
from ._detect import MCAP_MAGIC, STDIN

ROSBAG1_MAGIC = b"#ROSBAG V2.0\n"
SQLITE_MAGIC = b"SQLite format 3\x00"
CONTRACT_TOPIC_PREFIX = "/obs/"


def mcap_profile(head: bytes) -> str | None:
    """The profile of an MCAP's Header record, from the file's first bytes (or None)."""
    if not head.startswith(MCAP_MAGIC) or len(head) < 22 or head[8] != 0x01:
        return None
    try:
        (size,) = struct.unpack_from("<I", head, 17)
        return head[21 : 21 + size].decode("utf-8")
    except (struct.error, UnicodeDecodeError):
        return None


def foreign_kind(path: str | Path) -> str | None:
    """``rosbag2``, ``rosbag1``, ``db3`` or ``mcap-ros2`` for logs rosbags reads; else None.

    An MCAP with another profile is not decided here (see :func:`is_contract_mcap`).
    """
    if str(path) == STDIN:
        head = _detect.read_stdin()[:64]
    else:
        p = Path(path)
        if p.is_dir():
            return "rosbag2" if (p / "metadata.yaml").is_file() else None
        try:
            with open(p, "rb") as f:
                head = f.read(64)
        except OSError:
            return None
    if head.startswith(ROSBAG1_MAGIC):
        return "rosbag1"
    if head.startswith(SQLITE_MAGIC):
        return "db3"
    if mcap_profile(head) == "ros2":
        return "mcap-ros2"
    return None


def mcap_channels(stream: IO[bytes]) -> list[tuple[str, str]] | None:
    """(topic, message encoding) of an MCAP's channels, or None if it cannot tell.

    From the summary or, without one, from the records before the first
    message.  The stream is left at the start.
    """
    from mcap.reader import make_reader

    channels: list[Any] = []
    try:
        summary = make_reader(stream).get_summary()
        if summary is not None and summary.channels:
            channels = list(summary.channels.values())
        else:
            from mcap.records import Channel, Message
            from mcap.stream_reader import StreamReader

            stream.seek(0)
            for rec in StreamReader(stream, skip_magic=False).records:
                if isinstance(rec, Channel):
                    channels.append(rec)
                elif isinstance(rec, Message) and len(channels) > 0:
                    break
    except Exception:  # a cut or corrupt file: leave it to the contract reader to report
        return None
    finally:
        stream.seek(0)
    return [(c.topic, c.message_encoding) for c in channels] or None


def is_contract_mcap(stream: IO[bytes]) -> bool:
    """Whether an MCAP (not profile ``ros2``) is in cvatool's contract form.

    True when a channel ``/cmd``, ``/obs/<agent>`` or ``/reward`` exists (see
    :func:`mcap_channels`), whatever its encoding (the contract reader says
    when it is not JSON), and when that cannot be told (the contract reader
    then reports what is wrong).
    """
    channels = mcap_channels(stream)
    if channels is None:
        return True
    return any(
        topic in ("/cmd", "/reward") or topic.startswith(CONTRACT_TOPIC_PREFIX)
        for topic, _ in channels
    )

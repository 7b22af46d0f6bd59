"""One decoder per source format: what a foreign log holds, and its messages in log-time order.

* ROS 2 MCAP (profile ``ros2``), rosbag2 folders (``metadata.yaml`` with
  ``.db3`` or ``.mcap`` storage), a bare ``.db3``, and ROS 1 ``.bag`` files
  are read by rosbags (:class:`RosbagsSource`), which orders messages by log
  time across chunks and files.
* Any other MCAP (JSON messages as the Foxglove SDK writes them, or CDR and
  ROS 1 messages under another profile) is read by the ``mcap`` package
  (:class:`McapSource`).

A source gives each topic's :class:`Topic` facts, a decoder per topic
(:mod:`._decoders`), and the raw messages.  Library failures become
:class:`~cvatool.errors.LogError` naming the file.
"""

from __future__ import annotations

import json
import shutil
import tempfile
from collections.abc import Collection, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from ...errors import LogError
from .. import _detect
from .._detect import MCAP_MAGIC, STDIN
from .._sniff import foreign_kind
from ._decoders import JsonDecoder, RosDecoder, TopicDecoder

DECODABLE = ("cdr", "ros1", "json")


@dataclass(frozen=True)
class Topic:
    """What a log says about one topic before its messages are read.

    Attributes
    ----------
    name : str
        As ROS prints it (``/cmd_vel``).
    msgtype : str
        The message type (``geometry_msgs/msg/TwistStamped``) or schema name.
    encoding : str
        ``cdr``, ``ros1``, ``json``, or another (undecodable) encoding.
    count : int or None
        Messages, where the file's index says.
    """

    name: str
    msgtype: str
    encoding: str
    count: int | None


class Source:
    """A foreign log open for reading (use as a context manager)."""

    path: str
    format: str
    topics: dict[str, Topic]

    def decoder(self, topic: str) -> TopicDecoder:
        """The decoder of one topic's messages."""
        raise NotImplementedError

    def messages(self, topics: Collection[str]) -> Iterator[tuple[str, int, bytes]]:
        """(topic, log time in ns, raw message) of these topics, in log-time order."""
        raise NotImplementedError

    def close(self) -> None:
        """Release the file."""

    def __enter__(self) -> Source:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def unsupported(self, topic: str) -> LogError:
        """The error for a topic whose encoding cvatool cannot decode."""
        t = self.topics[topic]
        return LogError(
            self.path,
            f"topic {topic} has message encoding {t.encoding!r}, which cvatool cannot decode "
            f"(it reads {', '.join(DECODABLE)})",
        )


def _fail(path: str, err: Exception, what: str = "cannot read") -> LogError:
    text = " ".join(str(a) for a in err.args) if err.args else type(err).__name__
    return LogError(path, f"{what}: {text.strip().rstrip('.')}")


# -- rosbags ------------------------------------------------------------------------------


class RosbagsSource(Source):
    """ROS 2 MCAP, rosbag2 folders and ``.db3`` files, and ROS 1 bags, through rosbags."""

    def __init__(self, path: str, file: Path, ros1: bool, fmt: str, spool: Path | None) -> None:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore

        self.path = path
        self.format = fmt
        self.ros1 = ros1
        self._spool = spool
        self._standard = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.LATEST)
        try:
            self._reader = AnyReader([file], default_typestore=self._standard)
            self._reader.open()
        except Exception as err:  # rosbags' reader errors, and OSError from the files
            self.close()
            raise _fail(path, err) from err
        self.topics = {}
        self._connections: dict[str, list[Any]] = {}
        for conn in self._reader.connections:
            encoding = "ros1" if ros1 else getattr(conn.ext, "serialization_format", "cdr")
            old = self.topics.get(conn.topic)
            count = conn.msgcount + (old.count or 0 if old else 0)
            self.topics[conn.topic] = Topic(
                conn.topic, _ros_type(conn.msgtype, ros1), encoding, count
            )
            self._connections.setdefault(conn.topic, []).append(conn)
        self._decoders: dict[str, TopicDecoder] = {}

    def decoder(self, topic: str) -> TopicDecoder:
        if topic not in self._decoders:
            t = self.topics[topic]
            if t.encoding not in ("cdr", "ros1"):
                raise self.unsupported(topic)
            conn = self._connections[topic][0]
            msgtype = conn.msgtype
            store = self._reader.typestore
            if msgtype not in store.fielddefs or not conn.msgdef.data.strip():
                if msgtype not in self._standard.fielddefs:
                    raise LogError(
                        self.path,
                        f"the message definition of {t.msgtype} (topic {topic}) is missing "
                        "from the file, and it is not a standard ROS message type",
                    )
                store = self._standard
            self._decoders[topic] = RosDecoder(store, msgtype, self.ros1, t.msgtype)
        return self._decoders[topic]

    def messages(self, topics: Collection[str]) -> Iterator[tuple[str, int, bytes]]:
        conns = [c for t in topics for c in self._connections.get(t, [])]
        if not conns:
            return
        it = self._reader.messages(connections=conns)
        while True:
            try:
                conn, log_time, raw = next(it)
            except StopIteration:
                return
            except Exception as err:  # a truncated or corrupt bag: rosbags' own errors
                raise _fail(self.path, err, "truncated or corrupt bag") from err
            yield conn.topic, log_time, raw

    def close(self) -> None:
        reader = getattr(self, "_reader", None)
        if reader is not None and reader.stack is not None:
            reader.close()
        if self._spool is not None:
            shutil.rmtree(self._spool, ignore_errors=True)
            self._spool = None


def _ros_type(msgtype: str, ros1: bool) -> str:
    """A type name as the ROS of the bag prints it (ROS 1 has no ``/msg/``)."""
    return msgtype.replace("/msg/", "/") if ros1 else msgtype


# -- mcap ---------------------------------------------------------------------------------


class McapSource(Source):
    """Any MCAP, through the ``mcap`` package: JSON, CDR or ROS 1 messages, indexed or not."""

    def __init__(self, path: str, stream: IO[bytes]) -> None:
        from mcap.reader import make_reader

        self.path = path
        self.format = "MCAP"
        self._stream = stream
        self._reader = make_reader(stream)
        self._indexed = True
        self._schemas: dict[int, Any] = {}
        self._channels: dict[str, Any] = {}
        counts: dict[int, int] = {}
        try:
            summary = self._reader.get_summary()
            complete = summary is not None and bool(summary.channels)
            if summary is not None and complete:
                self._schemas = dict(summary.schemas)
                for ch in summary.channels.values():
                    self._channels.setdefault(ch.topic, ch)
                if summary.statistics is not None:
                    counts = dict(summary.statistics.channel_message_counts)
                # A summary may leave the schemas out (they are in the data section only).
                complete = all(
                    ch.schema_id == 0 or ch.schema_id in self._schemas
                    for ch in summary.channels.values()
                )
            if not complete:
                self._indexed = False
                counts = self._scan()
        except LogError:
            raise
        except Exception as err:  # the mcap package's errors: a cut or corrupt file
            raise _fail(path, err, "truncated or corrupt MCAP") from err
        self.topics = {}
        for topic, ch in self._channels.items():
            schema = self._schemas.get(ch.schema_id)
            name = schema.name if schema is not None else ""
            self.topics[topic] = Topic(topic, name, ch.message_encoding, counts.get(ch.id))
        self._decoders: dict[str, TopicDecoder] = {}

    def _scan(self) -> dict[int, int]:
        """Channels and counts of an MCAP without a summary: one pass over it."""
        from mcap.reader import NonSeekingReader

        counts: dict[int, int] = {}
        self._stream.seek(0)
        for schema, channel, _ in NonSeekingReader(self._stream).iter_messages():
            self._channels.setdefault(channel.topic, channel)
            if schema is not None:
                self._schemas[schema.id] = schema
            counts[channel.id] = counts.get(channel.id, 0) + 1
        self._stream.seek(0)
        return counts

    def decoder(self, topic: str) -> TopicDecoder:
        if topic not in self._decoders:
            ch = self._channels[topic]
            schema = self._schemas.get(ch.schema_id)
            enc = ch.message_encoding
            if enc == "json":
                doc = None
                if schema is not None and schema.encoding == "jsonschema" and schema.data:
                    try:
                        doc = json.loads(schema.data)
                    except ValueError as err:
                        raise LogError(
                            self.path, f"topic {topic}: its JSON schema is not JSON"
                        ) from err
                self._decoders[topic] = JsonDecoder(doc, self.topics[topic].msgtype)
            elif enc in ("cdr", "ros1"):
                self._decoders[topic] = self._ros_decoder(topic, schema, ros1=enc == "ros1")
            else:
                raise self.unsupported(topic)
        return self._decoders[topic]

    def _ros_decoder(self, topic: str, schema: Any, ros1: bool) -> TopicDecoder:
        from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

        name = schema.name if schema is not None else ""
        encoding = schema.encoding if schema is not None else ""
        if schema is None or not schema.data:
            raise LogError(
                self.path,
                f"the message definition of topic {topic} ({name or 'no schema'}) "
                "is missing from the file",
            )
        msgtype = name if "/msg/" in name else name.replace("/", "/msg/", 1)
        store = get_typestore(Stores.EMPTY)
        text = schema.data.decode("utf-8", "replace")
        try:
            if encoding in ("ros2msg", "ros1msg"):
                store.register(get_types_from_msg(text, msgtype))
            elif encoding in ("ros2idl", "omgidl"):
                store.register(get_types_from_idl(text))
            else:
                raise LogError(
                    self.path,
                    f"topic {topic} has schema encoding {encoding!r}, "
                    "which cvatool cannot decode (it reads ros2msg, ros2idl, ros1msg, jsonschema)",
                )
        except LogError:
            raise
        except Exception as err:  # rosbags' TypesysError: a definition it cannot parse
            raise _fail(self.path, err, f"topic {topic}: bad message definition") from err
        if msgtype not in store.fielddefs:
            raise LogError(self.path, f"topic {topic}: its schema does not define {name}")
        return RosDecoder(store, msgtype, ros1, name)

    def messages(self, topics: Collection[str]) -> Iterator[tuple[str, int, bytes]]:
        wanted = [t for t in topics if t in self._channels]
        if not wanted:
            return
        self._stream.seek(0)
        if self._indexed:
            it = self._reader.iter_messages(topics=wanted, log_time_order=True)
        else:  # in file order: the aligner sorts each topic's samples by time itself
            from mcap.reader import NonSeekingReader

            it = NonSeekingReader(self._stream).iter_messages(topics=wanted)
        while True:
            try:
                _, channel, message = next(it)
            except StopIteration:
                return
            except Exception as err:  # the mcap package's errors: a cut or corrupt file
                raise _fail(self.path, err, "truncated or corrupt MCAP") from err
            yield channel.topic, message.log_time, message.data

    def close(self) -> None:
        self._stream.close()


# -- opening ------------------------------------------------------------------------------


def open_source(path: str | Path) -> Source:
    """Open a foreign log for reading.

    Raises
    ------
    LogError
        A missing file, a format that is not a ROS bag or MCAP, or a file
        the readers refuse.
    """
    source = str(path)
    kind = foreign_kind(path)
    spool: Path | None = None
    if source == STDIN:
        data = _detect.read_stdin()
        if kind is None and data.startswith(MCAP_MAGIC):
            import io as _stdio

            return McapSource(source, _stdio.BytesIO(data))
        if kind in (None, "rosbag2"):
            raise LogError(source, "unknown format (not a ROS bag or MCAP)")
        spool = Path(tempfile.mkdtemp(prefix="cvatool-"))
        file = spool / (
            "log.bag" if kind == "rosbag1" else "log.db3" if kind == "db3" else "log.mcap"
        )
        file.write_bytes(data)
    else:
        file = Path(path)
        if not file.exists():
            raise LogError(source, "no such file")
        if file.is_dir() and kind is None:
            raise LogError(source, "is a folder without metadata.yaml (not a rosbag2 bag)")
        if (
            kind in ("db3", "mcap-ros2", "rosbag1")
            and file.suffix != {"db3": ".db3", "mcap-ros2": ".mcap", "rosbag1": ".bag"}[kind]
        ):
            spool = Path(tempfile.mkdtemp(prefix="cvatool-"))  # rosbags picks the reader by suffix
            link = spool / ("log" + {"db3": ".db3", "mcap-ros2": ".mcap", "rosbag1": ".bag"}[kind])
            link.symlink_to(file.resolve())
            file = link
    if kind == "rosbag1":
        return RosbagsSource(source, file, True, "ROS 1 bag", spool)
    if kind in ("rosbag2", "db3", "mcap-ros2"):
        fmt = {"rosbag2": "rosbag2", "db3": "rosbag2 (sqlite3)", "mcap-ros2": "ROS 2 MCAP"}[kind]
        return RosbagsSource(source, file, False, fmt, spool)
    try:
        stream = open(file, "rb")  # noqa: SIM115  (the source closes it)
    except OSError as err:
        raise LogError(source, f"cannot open: {err.strerror or err}") from err
    if not stream.read(8).startswith(MCAP_MAGIC):
        stream.close()
        raise LogError(source, "unknown format (not a ROS bag or MCAP)")
    stream.seek(0)
    return McapSource(source, stream)

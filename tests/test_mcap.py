"""MCAP as a first-class format (issue 12, CONTRACT 2).

Indexed files that other readers use (the ``mcap`` package's seeking reader
here; ``@mcap/core`` under node in ``test_mcap_node.py``), salvage within one
chunk at every cut offset, log-time order whatever the write order, foreign
topics listed and ignored, truth and ``truncated`` carried losslessly, extra
channels for other tools, and the fast JSON decoder agreeing with the
reference one.
"""

from __future__ import annotations

import io as stdio
import json
import struct
import zlib
from pathlib import Path
from typing import Any

import jsonschema
import numpy as np
import pandas as pd
import pyarrow as pa
import pytest
import zstandard
from child_process import run_python
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap.records import Chunk, DataEnd, Footer, Message, MessageIndex, SummaryOffset
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import Writer
from typer.testing import CliRunner

from cvatool import io
from cvatool.cli import app
from cvatool.contract import NAME_RE, Log
from cvatool.errors import LogError
from cvatool.io import mcap as mcap_form
from cvatool.io._mcap_json import ChannelDecoder
from cvatool.io._mcap_reader import McapLogReader

TRUTH = {"learner": ("x", "y", "theta"), "ball": ("x", "y", "vx", "vy")}


def sim_like(make_log, rows: int = 600, episodes: int = 2) -> Log:
    """A contract log with every kind of column: u, y (with NaN), reward, done, truncated, truth."""
    log = make_log(rows=rows, episodes=episodes)
    t = log.table.copy()
    t["truncated"] = t["done"] & (t["episode"] % 2 == 0)
    rng = np.random.default_rng(3)
    for obj, names in TRUTH.items():
        for name in names:
            t[f"truth.{obj}.{name}"] = rng.normal(size=rows)
    return Log(table=t, metadata=log.metadata)


def expected_messages(table: pd.DataFrame) -> list[tuple[str, int, dict[str, object]]]:
    """The messages CONTRACT 2 puts in a file for ``table``, from the table alone.

    One message per channel and step, except that a step whose fields on a
    channel are all not observed has none there (the row keeps its /cmd).
    """
    out = []
    ts = table["timestamp"].to_numpy()
    ep = table["episode"].to_numpy()
    for i in range(len(table)):
        row = table.iloc[i]
        groups: dict[str, dict[str, object]] = {}
        for col in table.columns:
            if col in ("timestamp", "episode"):
                continue
            if col.startswith("u."):
                topic, field = "/cmd", col[2:]
            elif col.startswith("y."):
                _, agent, field = col.split(".")
                topic = f"/obs/{agent}"
            elif col.startswith("truth."):
                _, obj, field = col.split(".")
                topic = f"/truth/{obj}"
            else:
                topic, field = "/reward", col
            v = row[col]
            value = bool(v) if isinstance(v, np.bool_ | bool) else None if np.isnan(v) else float(v)
            groups.setdefault(topic, {"episode": int(ep[i])})[field] = value
        for topic, doc in groups.items():
            observed = any(v is not None for k, v in doc.items() if k != "episode")
            if observed or topic == "/cmd":
                out.append((topic, int(ts[i]), doc))
    return out


def _read_all(path: Path) -> list[tuple[str, int, dict[str, object]]]:
    with open(path, "rb") as f:
        return [
            (c.topic, m.log_time, json.loads(m.data))
            for _, c, m in make_reader(f, validate_crcs=True).iter_messages(log_time_order=False)
        ]


def _key(m: tuple[str, int, dict[str, object]]) -> tuple[int, str, str]:
    return (m[1], m[0], json.dumps(m[2], sort_keys=True))


# -- indexed files ---------------------------------------------------------------------------


def test_the_summary_and_the_indexes_are_complete(tmp_path: Path, make_log) -> None:
    log = sim_like(make_log, rows=1000)
    path = tmp_path / "x.mcap"
    io.write_log(log, path)
    data = path.read_bytes()
    records = list(StreamReader(stdio.BytesIO(data), validate_crcs=True, emit_chunks=True).records)
    # every chunk is followed by one MessageIndex per channel in it, listing its messages exactly
    chunks = [i for i, r in enumerate(records) if isinstance(r, Chunk)]
    assert len(chunks) == 4  # 1000 steps in chunks of 256
    for i in chunks:
        chunk = records[i]
        assert isinstance(chunk, Chunk)
        inside = breakup_chunk(chunk, validate_crc=True)
        offsets: dict[int, list[tuple[int, int]]] = {}
        pos = 0
        assert chunk.compression == "zstd"
        raw = zstandard.ZstdDecompressor().decompress(chunk.data)
        while pos < len(raw):
            opcode, length = struct.unpack_from("<BQ", raw, pos)
            assert opcode == 0x05  # only messages in cvatool's chunks
            cid, _, log_time = struct.unpack_from("<HIQ", raw, pos + 9)
            offsets.setdefault(cid, []).append((log_time, pos))
            pos += 9 + length
        indexes: list[MessageIndex] = []
        j = i + 1
        while j < len(records):
            rec = records[j]
            if not isinstance(rec, MessageIndex):
                break
            indexes.append(rec)
            j += 1
        assert {ix.channel_id: ix.records for ix in indexes} == offsets
        assert len(inside) == sum(len(v) for v in offsets.values())
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics is not None
    messages = _read_all(path)
    stats = summary.statistics
    assert stats.message_count == len(messages) and stats.chunk_count == 4
    assert stats.schema_count == len(summary.schemas) == 5 and stats.channel_count == 5
    by_topic = {c.topic: c.id for c in summary.channels.values()}
    for topic, cid in by_topic.items():
        assert stats.channel_message_counts[cid] == sum(m[0] == topic for m in messages)
    for ci in summary.chunk_indexes:
        assert ci.message_index_offsets and ci.message_index_length > 0
    # summary offsets point at each group; the footer's CRC covers the summary
    footer = records[-1]
    assert isinstance(footer, Footer) and footer.summary_crc != 0
    crc_end = len(data) - 8 - 4  # up to the footer's summary_offset_start field
    assert zlib.crc32(data[footer.summary_start : crc_end]) == footer.summary_crc
    groups = {r.group_opcode for r in records if isinstance(r, SummaryOffset)}
    assert groups == {0x03, 0x04, 0x0B, 0x0D, 0x08}
    data_end = next(r for r in records if isinstance(r, DataEnd))
    assert data_end.data_section_crc != 0  # and StreamReader(validate_crcs=True) checked it
    assert sorted(messages, key=_key) == sorted(expected_messages(log.table), key=_key)


def test_time_range_queries_of_the_indexed_python_reader(tmp_path: Path, make_log) -> None:
    log = sim_like(make_log, rows=1000, episodes=2)  # timestamps restart in episode 1
    path = tmp_path / "x.mcap"
    io.write_log(log, path)
    expected = expected_messages(log.table)
    t = log.table["timestamp"]
    ranges = [(0, 10**15), (int(t.iloc[3]), int(t.iloc[300])), (int(t.iloc[100]), int(t.iloc[200]))]
    for lo, hi in ranges:
        with open(path, "rb") as f:
            reader = make_reader(f, validate_crcs=True)
            got = [
                (c.topic, m.log_time, json.loads(m.data))
                for _, c, m in reader.iter_messages(starting_at=lo, ending_before=hi)
            ]
        want = [m for m in expected if lo <= m[1] < hi]
        assert len(got) == len(want) > 0
        assert sorted(got, key=_key) == sorted(want, key=_key)
        assert [m[1] for m in got] == sorted(m[1] for m in got)  # in log-time order


# -- chunk size and salvage -----------------------------------------------------------------


def _chunk_steps(path: Path) -> list[set[int]]:
    """The steps (sequence numbers) of each chunk, in file order."""
    out = []
    with open(path, "rb") as f:
        for rec in StreamReader(f, emit_chunks=True).records:
            if isinstance(rec, Chunk):
                out.append({m.sequence for m in breakup_chunk(rec) if isinstance(m, Message)})
    return out


def test_chunks_hold_whole_steps_at_most_256_or_1_mib(tmp_path: Path, make_log) -> None:
    io.write_log(make_log(rows=1000), tmp_path / "a.mcap")
    steps = _chunk_steps(tmp_path / "a.mcap")
    assert [len(s) for s in steps] == [256, 256, 256, 232]
    assert [min(s) for s in steps] == [0, 256, 512, 768]  # whole steps, in order
    # big messages on an extra channel: chunks stop at 1 MiB of records, or one step
    log = make_log(rows=100)
    sizes = [30_000] * 60 + [1_500_000] + [30_000] * 39
    camera = io.ExtraChannel(
        "/camera/learner", "foxglove.CompressedImage", b"{}", [b"x" * n for n in sizes]
    )
    io.write_log(log, tmp_path / "b.mcap", extra_channels=[camera])
    with open(tmp_path / "b.mcap", "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    big = [c for c in summary.chunk_indexes if c.uncompressed_size > 1 << 20]
    assert len(big) == 1  # the step whose image alone is over 1 MiB
    steps = _chunk_steps(tmp_path / "b.mcap")
    assert sorted(s for chunk in steps for s in chunk) == list(range(100))
    assert {60} in steps and all(len(s) <= 256 for s in steps)
    back = io.read_log(tmp_path / "b.mcap")
    pd.testing.assert_frame_equal(back.table, log.table)


def _salvaged_rows(data: bytes) -> tuple[int, pa.Table | None, str | None]:
    """Rows read from ``data`` with salvage (and the error, if nothing could be)."""
    reader = McapLogReader("x", stdio.BytesIO(data), None, salvage=True)
    try:
        batches = list(reader.batches())
    except LogError as err:
        return 0, None, err.problem
    table = pa.Table.from_batches(batches) if batches else None
    return (0 if table is None else table.num_rows), table, None


def test_every_cut_offset_loses_at_most_one_chunk(tmp_path: Path, make_log) -> None:
    # a small file (16 steps, chunks of 4) keeps reading it at each of its ~2 000 cuts quick
    log = make_log(rows=16, episodes=1)
    log = Log(table=log.table[["timestamp", "episode", "u.v"]], metadata={})
    buf = stdio.BytesIO()
    mcap_form.write(log, buf, chunk_steps=4)
    data = buf.getvalue()
    summary = make_reader(stdio.BytesIO(data)).get_summary()
    assert summary is not None
    starts = sorted(c.chunk_start_offset for c in summary.chunk_indexes)
    ends = sorted(c.chunk_start_offset + c.chunk_length for c in summary.chunk_indexes)
    assert len(starts) == 4
    whole = pa.Table.from_pandas(log.table, preserve_index=False)
    previous = 0
    for cut in range(len(data) + 1):
        rows, table, problem = _salvaged_rows(data[:cut])
        written = 4 * sum(s < cut for s in starts)  # steps with any byte before the cut
        assert rows >= previous, cut  # never fewer steps for a later cut
        assert written - 4 <= rows <= written, cut  # at most one chunk (4 steps) lost
        if rows != previous:
            assert table is not None and table.equals(whole.slice(0, rows)), cut
        if cut < ends[0]:
            assert problem == f"truncated MCAP: no complete chunk before byte {cut}", cut
        previous = rows
    assert previous == 16


def test_a_big_file_is_decoded_in_bounded_batches(
    tmp_path: Path, make_log, monkeypatch: pytest.MonkeyPatch
) -> None:
    from cvatool.io import _mcap_reader

    log = make_log(rows=3000, episodes=1)
    io.write_log(log, tmp_path / "x.mcap")
    sizes: list[int] = []
    decode = _mcap_reader.McapLogReader._decode

    def counting(self: McapLogReader, pieces: list[Any]) -> Any:
        sizes.append(sum(p.nbytes for p in pieces))
        return decode(self, pieces)

    monkeypatch.setattr(_mcap_reader, "DECODE_BYTES", 100_000)
    monkeypatch.setattr(_mcap_reader.McapLogReader, "_decode", counting)
    pd.testing.assert_frame_equal(io.read_log(tmp_path / "x.mcap").table, log.table)
    assert len(sizes) > 3 and max(sizes) < 100_000 + 70_000  # at most one chunk over


def test_batches_joined_in_one_reused_buffer_read_exactly(
    tmp_path: Path, make_log, monkeypatch: pytest.MonkeyPatch
) -> None:
    from cvatool.io import _mcap_reader, _mcap_split

    log = make_log(rows=3000, episodes=2)
    io.write_log(log, tmp_path / "x.mcap")
    buffers: list[int] = []
    join = _mcap_split.Scratch.join

    def recording(self: _mcap_split.Scratch, parts: list[bytes]) -> memoryview:
        out = join(self, parts)
        buffers.append(id(self.buf))
        return out

    monkeypatch.setattr(_mcap_reader, "DECODE_BYTES", 150_000)
    monkeypatch.setattr(_mcap_split.Scratch, "join", recording)
    pd.testing.assert_frame_equal(io.read_log(tmp_path / "x.mcap").table, log.table)
    # each batch overwrote the one before it in the same buffer, and every value is right
    assert len(buffers) > 3 and len(set(buffers)) < len(buffers)


def _rows_of(path: str) -> int:
    return len(io.read_log(path).table)


def test_reading_in_a_forked_worker_after_the_parent_read(tmp_path: Path, make_log) -> None:
    import multiprocessing

    io.write_log(make_log(rows=3000), tmp_path / "x.mcap")
    assert _rows_of(str(tmp_path / "x.mcap")) == 3000  # the parent's thread pool now exists
    with multiprocessing.get_context("fork").Pool(1) as workers:
        assert workers.apply_async(_rows_of, (str(tmp_path / "x.mcap"),)).get(timeout=60) == 3000


def test_a_cut_at_any_byte_of_a_default_file_loses_at_most_256_steps(tmp_path, make_log) -> None:
    io.write_log(make_log(rows=3000, episodes=1), tmp_path / "x.mcap")
    data = (tmp_path / "x.mcap").read_bytes()
    with open(tmp_path / "x.mcap", "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    starts = sorted(c.chunk_start_offset for c in summary.chunk_indexes)
    rng = np.random.default_rng(0)
    for cut in sorted(rng.integers(starts[0], len(data), 25).tolist()):
        rows, _, _ = _salvaged_rows(data[:cut])
        chunk = sum(s < cut for s in starts)
        written = min(3000, 256 * chunk)
        assert written - 256 <= rows <= written


def test_a_cut_chunk_gives_back_its_whole_zstd_blocks(tmp_path: Path, make_log) -> None:
    log = sim_like(make_log, rows=2000, episodes=1)
    with open(tmp_path / "x.mcap", "wb") as out:  # chunks of 1024 steps, ~440 KiB: 4 zstd blocks
        mcap_form.write(log, out, chunk_steps=1024, chunk_bytes=1 << 22)
    data = (tmp_path / "x.mcap").read_bytes()
    with open(tmp_path / "x.mcap", "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    chunks = sorted((c.chunk_start_offset, c.chunk_length) for c in summary.chunk_indexes)
    assert len(chunks) == 2
    offset, length = chunks[1]
    rows, table, _ = _salvaged_rows(data[: offset + int(0.8 * length)])  # inside chunk 1
    assert 1024 + 256 < rows < 2000  # the complete chunk, and the cut one's whole blocks
    assert table is not None
    whole = pa.Table.from_pandas(log.table, preserve_index=False)
    assert table.equals(whole.slice(0, rows))


def test_a_contract_channel_that_is_not_json_is_refused(tmp_path: Path) -> None:
    buf = stdio.BytesIO()
    w = Writer(buf)
    w.start()
    sid = w.register_schema("geometry_msgs/msg/Twist", "ros2msg", b"float64 x")
    cid = w.register_channel("/cmd", "cdr", sid)
    w.add_message(cid, log_time=0, publish_time=0, data=b"\x00" * 12)
    w.finish()
    for data in (buf.getvalue(), _without_summary(buf.getvalue())):
        (tmp_path / "x.mcap").write_bytes(data)
        with pytest.raises(LogError) as info:
            io.read_log(tmp_path / "x.mcap")
        assert info.value.problem == "channel /cmd has message encoding 'cdr', not 'json'"


# -- order ----------------------------------------------------------------------------------


def _writer_file(
    messages: list[tuple[str, int, bytes]], schemas: dict[str, bytes], **kwargs: object
) -> bytes:
    """An MCAP of ``messages`` in the order given, by the mcap package's Writer."""
    buf = stdio.BytesIO()
    w = Writer(buf, **kwargs)  # type: ignore[arg-type]
    w.start()
    ids = {}
    for topic, schema in schemas.items():
        sid = w.register_schema(f"x{topic}", "jsonschema", schema)
        ids[topic] = w.register_channel(topic, "json", sid)
    for seq, (topic, t, data) in enumerate(messages):
        w.add_message(ids[topic], log_time=t, publish_time=t, data=data, sequence=seq)
    w.finish()
    return buf.getvalue()


def _without_summary(data: bytes) -> bytes:
    """The same file with no summary section: data, DataEnd, an empty Footer, magic."""
    (summary_start,) = struct.unpack_from("<Q", data, len(data) - 8 - 20)
    footer = struct.pack("<BQQQI", 0x02, 20, 0, 0, 0)
    return data[:summary_start] + footer + data[:8]


@pytest.mark.parametrize(
    "layout", ["chunked", "small chunks", "unchunked", "no summary", "reversed", "stdin"]
)
def test_messages_are_read_in_log_time_order_whatever_the_write_order(
    tmp_path: Path, make_log, layout: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    log = make_log(rows=400, episodes=1)
    table = log.table
    expected = expected_messages(table)
    topics = ["/cmd", "/obs/ball", "/reward"]
    if layout == "reversed":
        ordered = sorted(expected, key=lambda m: -m[1])
    else:  # by topic, then time
        ordered = sorted(expected, key=lambda m: (topics.index(m[0]), m[1]))
    fields = {
        "/cmd": ["v", "phi"],
        "/obs/ball": ["xc", "yc"],
        "/reward": ["reward", "done"],
    }
    schemas = {t: json.dumps(mcap_form.channel_schema(t, f)).encode() for t, f in fields.items()}
    kwargs: dict[str, object] = {}
    if layout == "small chunks":
        kwargs["chunk_size"] = 600
    if layout == "unchunked":
        kwargs["use_chunking"] = False
    msgs = [(t, lt, json.dumps(doc).encode()) for t, lt, doc in ordered]
    data = _writer_file(msgs, schemas, **kwargs)
    if layout == "no summary":
        data = _without_summary(data)
    path = tmp_path / "other.mcap"
    path.write_bytes(data)
    if layout == "stdin":
        monkeypatch.setattr("cvatool.io._detect.read_stdin", lambda: data)
        path = Path("-")
    got = io.read_log(path)
    pd.testing.assert_frame_equal(got.table, table)
    chunks = list(io.iter_chunks(path, chunk_rows=64))
    pd.testing.assert_frame_equal(pd.concat(chunks, ignore_index=True), table)


def test_salvage_of_another_writers_file_stops_at_the_damaged_chunk(tmp_path, make_log) -> None:
    table = make_log(rows=400, episodes=1).table
    fields = {"/cmd": ["v", "phi"], "/obs/ball": ["xc", "yc"], "/reward": ["reward", "done"]}
    schemas = {t: json.dumps(mcap_form.channel_schema(t, f)).encode() for t, f in fields.items()}
    msgs = [(t, lt, json.dumps(doc).encode()) for t, lt, doc in expected_messages(table)]
    data = bytearray(_writer_file(msgs, schemas, chunk_size=2000))
    summary = make_reader(stdio.BytesIO(bytes(data))).get_summary()
    assert summary is not None and len(summary.chunk_indexes) > 6
    damaged = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)[5]
    middle = damaged.chunk_start_offset + damaged.chunk_length // 2
    data[middle : middle + 16] = bytes(16)
    path = tmp_path / "x.mcap"
    path.write_bytes(bytes(data))
    with pytest.raises(LogError, match=r"corrupt MCAP file after \d+ messages"):
        io.read_log(path)
    got = io.read_log(path, salvage=True).table
    before = table[table["timestamp"] < damaged.message_start_time]
    pd.testing.assert_frame_equal(got, before.reset_index(drop=True))


def test_only_real_contract_breaks_are_refused(tmp_path: Path) -> None:
    schemas = {"/cmd": b"{}"}
    twice = [("/cmd", 5, b'{"v":1}'), ("/cmd", 5, b'{"v":2}'), ("/cmd", 9, b'{"v":3}')]
    path = tmp_path / "x.mcap"
    path.write_bytes(_writer_file(twice, schemas))
    with pytest.raises(LogError) as info:
        io.read_log(path)
    assert str(info.value) == f"{path}: timestamps not strictly increasing in episode 0 (row 1)"
    # two episodes recorded side by side on one clock: one block of rows each (issue 17)
    side = [
        ("/cmd", t, json.dumps({"episode": e, "v": float(t + e)}).encode())
        for e in (0, 1)
        for t in (10, 20, 30)
    ]
    path.write_bytes(_writer_file(side, schemas))
    table = io.read_log(path).table
    assert table["timestamp"].tolist() == [10, 20, 30, 10, 20, 30]
    assert table["episode"].tolist() == [0, 0, 0, 1, 1, 1]
    assert table["u.v"].tolist() == [10.0, 20.0, 30.0, 11.0, 21.0, 31.0]


def test_a_foxglove_type_is_never_a_contract_stream(tmp_path: Path) -> None:
    # e.g. a pose on /truth/ball as foxglove.PoseInFrame: listed, not read as truth.ball.*
    buf = stdio.BytesIO()
    w = Writer(buf)
    w.start()
    cmd = w.register_channel("/cmd", "json", w.register_schema("cmd", "jsonschema", b"{}"))
    pose = w.register_schema("foxglove.PoseInFrame", "jsonschema", b"{}")
    ball = w.register_channel("/truth/ball", "json", pose)
    for t in (0, 5):
        w.add_message(cmd, log_time=t, publish_time=t, data=b'{"v": 1}')
        w.add_message(ball, log_time=t, publish_time=t, data=b'{"frame_id": "world", "pose": {}}')
    w.finish()
    (tmp_path / "x.mcap").write_bytes(buf.getvalue())
    assert list(io.read_log(tmp_path / "x.mcap").table.columns) == ["timestamp", "episode", "u.v"]
    listed = io.summarize(tmp_path / "x.mcap").other_topics
    assert [(t["topic"], t["schema"], t["messages"]) for t in listed] == [
        ("/truth/ball", "foxglove.PoseInFrame", 2)
    ]


def test_two_channels_on_one_topic_are_one_stream(tmp_path: Path) -> None:
    buf = stdio.BytesIO()
    w = Writer(buf)
    w.start()
    sid = w.register_schema("cmd", "jsonschema", b"{}")
    a, b = w.register_channel("/cmd", "json", sid), w.register_channel("/cmd", "json", sid)
    for t, cid, v in [(0, a, 1), (5, b, 2), (9, a, 3)]:
        w.add_message(cid, log_time=t, publish_time=t, data=json.dumps({"v": v}).encode())
    w.finish()
    (tmp_path / "x.mcap").write_bytes(buf.getvalue())
    table = io.read_log(tmp_path / "x.mcap").table
    assert table["timestamp"].tolist() == [0, 5, 9] and table["u.v"].tolist() == [1.0, 2.0, 3.0]


# -- foreign topics, truth, extra channels --------------------------------------------------


FOXGLOVE_TOPICS = [
    ("/camera/learner", "foxglove.CompressedImage"),
    ("/scene", "foxglove.SceneUpdate"),
    ("/tf", "foxglove.FrameTransforms"),
]


def _extras(rows: int) -> list[io.ExtraChannel]:
    def scene(start: int, stop: int) -> list[bytes | None]:
        return [json.dumps({"entities": [], "step": i}).encode() for i in range(start, stop)]

    camera = [
        json.dumps({"format": "png", "data": "AAAA", "step": i}).encode() if i % 3 == 0 else None
        for i in range(rows)
    ]
    tf = [json.dumps({"transforms": [], "step": i}).encode() for i in range(rows)]
    schema = b'{"type": "object"}'
    return [
        io.ExtraChannel(FOXGLOVE_TOPICS[0][0], FOXGLOVE_TOPICS[0][1], schema, camera),
        io.ExtraChannel(FOXGLOVE_TOPICS[1][0], FOXGLOVE_TOPICS[1][1], schema, scene),
        io.ExtraChannel(FOXGLOVE_TOPICS[2][0], FOXGLOVE_TOPICS[2][1], schema, tf),
    ]


def test_extra_channels_are_written_for_other_tools_and_ignored_here(tmp_path, make_log) -> None:
    log = sim_like(make_log, rows=300)
    path = tmp_path / "x.mcap"
    io.write_log(log, path, extra_channels=_extras(300))
    back = io.read_log(path)
    pd.testing.assert_frame_equal(back.table, log.table)
    t = log.table["timestamp"].tolist()
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        assert summary is not None
        names = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        got: dict[str, list[tuple[int, dict[str, object]]]] = {}
        for _, c, m in reader.iter_messages(log_time_order=False):
            if c.topic in dict(FOXGLOVE_TOPICS):
                assert c.message_encoding == "json"
                got.setdefault(c.topic, []).append((m.log_time, json.loads(m.data)))
    for topic, schema in FOXGLOVE_TOPICS:
        assert names[topic] == schema
    assert [d["step"] for _, d in got["/camera/learner"]] == list(range(0, 300, 3))
    for topic in ("/scene", "/tf"):
        assert [(lt, d["step"]) for lt, d in got[topic]] == list(zip(t, range(300), strict=True))
    summary_ = io.summarize(path)
    listed = {d["topic"]: (d["schema"], d["messages"]) for d in summary_.other_topics}
    assert listed == {
        "/camera/learner": ("foxglove.CompressedImage", 100),
        "/scene": ("foxglove.SceneUpdate", 300),
        "/tf": ("foxglove.FrameTransforms", 300),
    }
    result = CliRunner().invoke(app, ["inspect", "--json", str(path)])
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    assert [d["topic"] for d in doc["other_topics"]] == ["/camera/learner", "/scene", "/tf"]
    assert all(
        c["name"].split(".")[0] in ("u", "y", "reward", "done", "truncated", "truth")
        for c in doc["columns"]
    )
    text = CliRunner().invoke(app, ["inspect", str(path)]).stdout
    assert "other topics" in text and "foxglove.SceneUpdate" in text


def test_extra_channels_are_checked(tmp_path: Path, make_log) -> None:
    log = make_log(rows=10)
    with pytest.raises(ValueError, match="contract topic"):
        io.write_log(log, tmp_path / "x.mcap", [io.ExtraChannel("/obs/cam", "x", b"", [None] * 10)])
    with pytest.raises(ValueError, match="got 9 messages for rows 0..9"):
        io.write_log(log, tmp_path / "x.mcap", [io.ExtraChannel("/tf", "x", b"", [b"{}"] * 9)])
    with pytest.raises(ValueError, match="must be bytes or None"):
        strings: Any = ["{}"] * 10
        io.write_log(log, tmp_path / "x.mcap", [io.ExtraChannel("/tf", "x", b"", strings)])
    with pytest.raises(LogError, match=r"extra channels \(/tf\) need an .mcap output"):
        io.write_log(log, tmp_path / "x.parquet", [io.ExtraChannel("/tf", "x", b"", [None] * 10)])
    assert list(tmp_path.iterdir()) == []
    # any schema and message encoding: the bytes go through untouched
    raw = [bytes([i, 0, 255]) for i in range(10)]
    extra = io.ExtraChannel("/blob", "pkg.Blob", b"\x00\x01", raw, "protobuf", "protobuf")
    io.write_log(log, tmp_path / "x.mcap", [extra])
    with open(tmp_path / "x.mcap", "rb") as f:
        got = [
            (s.name, s.encoding, s.data, c.message_encoding, m.data)
            for s, c, m in make_reader(f).iter_messages(topics=["/blob"], log_time_order=False)
            if s is not None
        ]
    assert got == [("pkg.Blob", "protobuf", b"\x00\x01", "protobuf", r) for r in raw]
    pd.testing.assert_frame_equal(io.read_log(tmp_path / "x.mcap").table, log.table)


def test_extra_channels_over_many_blocks_and_their_errors(make_log) -> None:
    """Extra channels are asked for block by block (one ahead, in their own thread), in order."""
    import threading

    log = sim_like(make_log, rows=300)
    calls: list[tuple[int, int]] = []

    def steps(start: int, stop: int) -> list[bytes | None]:
        calls.append((start, stop))
        return [json.dumps({"step": i}).encode() if i % 7 else None for i in range(start, stop)]

    buf = stdio.BytesIO()
    extra = io.ExtraChannel("/steps", "x.Step", b"{}", steps)
    mcap_form.write(log, buf, extra_channels=[extra], chunk_steps=1)  # blocks of 64 rows
    assert calls == [(a, min(a + 64, 300)) for a in range(0, 300, 64)]
    got = [
        (m.log_time, json.loads(m.data)["step"])
        for _, c, m in make_reader(stdio.BytesIO(buf.getvalue())).iter_messages(
            topics=["/steps"], log_time_order=False
        )
    ]
    t = log.table["timestamp"].tolist()
    assert got == [(t[i], i) for i in range(300) if i % 7]

    def broken(start: int, stop: int) -> list[bytes | None]:
        if start >= 128:
            raise RuntimeError(f"cannot draw rows {start}..{stop - 1}")
        return [None] * (stop - start)

    before = {th.name for th in threading.enumerate()}
    with pytest.raises(RuntimeError, match="cannot draw rows 128..191"):
        broke = io.ExtraChannel("/steps", "x", b"{}", broken)
        mcap_form.write(log, stdio.BytesIO(), extra_channels=[broke], chunk_steps=1)
    left = {th.name for th in threading.enumerate()} - before
    assert not any(name.startswith("cvatool-extra") for name in left)


def test_truth_and_truncated_are_carried_losslessly(tmp_path: Path, make_log) -> None:
    log = sim_like(make_log, rows=300)
    io.write_log(log, tmp_path / "a.parquet")
    first = io.read_log(tmp_path / "a.parquet")
    io.write_log(first, tmp_path / "b.mcap")
    second = io.read_log(tmp_path / "b.mcap")
    pd.testing.assert_frame_equal(second.table, log.table)
    io.write_log(second, tmp_path / "c.parquet")
    pd.testing.assert_frame_equal(io.read_log(tmp_path / "c.parquet").table, log.table)
    # analysis selections leave truth out, keep truncated beside done
    cols = list(io.read_log(tmp_path / "b.mcap", columns=["u.*", "y.*"]).table.columns)
    assert "truncated" in cols and not any(c.startswith("truth.") for c in cols)
    static = {k: io.load_schema(f"log_{k}") for k in ("cmd", "obs", "reward", "truth")}
    checks = {k: jsonschema.Draft202012Validator(v) for k, v in static.items()}
    embedded: dict[int, jsonschema.Draft202012Validator] = {}
    seen = {}
    with open(tmp_path / "b.mcap", "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            assert schema is not None
            kind = channel.topic.split("/")[1]
            doc = json.loads(message.data)
            if schema.id not in embedded:
                embedded[schema.id] = jsonschema.Draft202012Validator(json.loads(schema.data))
            embedded[schema.id].validate(doc)
            checks[kind].validate(doc)
            seen[channel.topic] = (schema.name, sorted(doc))
    assert seen["/truth/learner"] == ("cvatool.Truth.learner", ["episode", "theta", "x", "y"])
    assert seen["/truth/ball"] == ("cvatool.Truth.ball", ["episode", "vx", "vy", "x", "y"])
    assert seen["/reward"] == ("cvatool.Reward", ["done", "episode", "reward", "truncated"])
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate({"episode": 0, "x": "1"}, static["truth"])
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate({"episode": 0, "truncated": 1}, static["reward"])


def test_a_foreign_contract_file_with_foxglove_topics_reads_as_before(tmp_path: Path) -> None:
    msgs = [
        ("/tf", 0, b'{"transforms": []}'),
        ("/cmd", 0, b'{"v": 1}'),
        ("/camera/x", 0, b'{"format": "png"}'),
        ("/cmd", 5, b'{"v": -1}'),
        ("/truth/ball", 5, b'{"x": 0.5}'),
        ("/scene", 9, b"{}"),
        ("/cmd", 9, b'{"v": 0}'),
    ]
    schemas = {t: b"{}" for t in ("/tf", "/cmd", "/camera/x", "/truth/ball", "/scene")}
    path = tmp_path / "x.mcap"
    path.write_bytes(_writer_file(msgs, schemas))
    table = io.read_log(path).table
    assert list(table.columns) == ["timestamp", "episode", "u.v", "truth.ball.x"]
    assert table["u.v"].tolist() == [1.0, -1.0, 0.0]
    np.testing.assert_array_equal(table["truth.ball.x"], [np.nan, 0.5, np.nan])
    assert [t["topic"] for t in io.summarize(path).other_topics] == ["/camera/x", "/scene", "/tf"]


def test_reading_an_mcap_log_loads_no_pandas(tmp_path: Path, make_log) -> None:
    io.write_log(make_log(rows=3000), tmp_path / "x.mcap")
    table = make_log(rows=3000).table
    fields = {"/cmd": ["v", "phi"], "/obs/ball": ["xc", "yc"], "/reward": ["reward", "done"]}
    schemas = {t: json.dumps(mcap_form.channel_schema(t, f)).encode() for t, f in fields.items()}
    msgs = [(t, lt, json.dumps(doc).encode()) for t, lt, doc in expected_messages(table)]
    (tmp_path / "other.mcap").write_bytes(_writer_file(sorted(msgs, key=lambda m: m[0]), schemas))
    data = (tmp_path / "x.mcap").read_bytes()
    (tmp_path / "cut.mcap").write_bytes(data[: len(data) // 2])
    code = (
        "import sys\nfrom cvatool import io\n"
        "for p, salvage in [('x.mcap', False), ('other.mcap', False), ('cut.mcap', True)]:\n"
        "    n = sum(b.num_rows for b in io.iter_batches(p, salvage=salvage))\n"
        "    assert n > 0, p\n"
        "print('pandas' in sys.modules)\n"
    )
    done = run_python(code, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "False"


# -- the fast JSON decoder agrees with the reference one ------------------------------------


TOKENS = st.one_of(
    st.sampled_from(
        [
            "0",
            "-0",
            "1",
            "-1",
            "0.5",
            "-0.0",
            "1e400",
            "-1e400",
            "1e-400",
            "1E5",
            "2.5e+3",
            "null",
            "NaN",
            "Infinity",
            "+1",
            ".5",
            "1.",
            "01",
            "-01",
            "1e",
            "true",
            "false",
            '"1"',
            "[1]",
            "{}",
            "12345678901234567890123",
            "9" * 400,
            " 1",
            "1 ",
            "0x10",
        ]
    ),
    st.floats(allow_nan=False, allow_infinity=False).map(repr),
    st.integers(-(2**70), 2**70).map(str),
)


VALID = st.one_of(
    st.sampled_from(["0", "-0", "-0.0", "null", "1e400", "1e-400", "1E5", "2.5e+3", "9" * 400]),
    st.floats(allow_nan=False, allow_infinity=False).map(repr),
    st.integers(-(2**70), 2**70).map(str),
)


@st.composite
def payload_batches(draw: st.DrawFn) -> tuple[str, list[bytes]]:
    """Batches of messages: half in cvatool's form (valid JSON tokens), half anything goes."""
    topic = draw(st.sampled_from(["/obs/ball", "/reward"]))
    keys = ["xc", "yc"] if topic == "/obs/ball" else ["reward", "done", "truncated"]
    clean = draw(st.booleans())
    n = draw(st.integers(1, 6))
    out = []
    for _ in range(n):
        episodes = ["0", "3", "-2", "-0"]
        if not clean:
            episodes += ["1.0", "null", "99999999999999999999"]
        parts = [("episode", draw(st.sampled_from(episodes)))]
        for k in keys:
            if k in ("done", "truncated"):
                flags = ["true", "false"] + ([] if clean else ["null", "1"])
                parts.append((k, draw(st.sampled_from(flags))))
            else:
                parts.append((k, draw(VALID if clean else TOKENS)))
        mutations = (
            ["none"]
            if clean
            else ["none"] * 6
            + ["swap", "drop", "dup", "space", "escape", "bytes", "trailing", "badkey"]
        )
        mutation = draw(st.sampled_from(mutations))
        if mutation == "swap" and len(parts) > 2:
            parts[1], parts[2] = parts[2], parts[1]
        elif mutation == "drop":
            parts.pop(draw(st.integers(0, len(parts) - 1)))
        elif mutation == "dup":
            parts.append(parts[-1])
        elif mutation == "badkey":
            parts.append(("bad-name", "1"))
        sep = ", " if mutation == "space" else ","
        keyfmt = '"\\u0078{}"' if mutation == "escape" else '"{}"'
        text = (
            "{"
            + sep.join(
                (keyfmt.format(k[1:]) if mutation == "escape" and k == "xc" else f'"{k}"') + ":" + v
                for k, v in parts
            )
            + "}"
        )
        if mutation == "trailing":
            text += " x"
        raw = text.encode()
        if mutation == "bytes":
            raw = raw[:-1] + b"\xff}"
        out.append(raw)
    return topic, out


def _decode(topic: str, messages: list[bytes], fast: bool) -> tuple[Any, ...]:
    prefix = "y.ball." if topic == "/obs/ball" else ""

    def column(field: str) -> str:
        if prefix == "" and field not in ("reward", "done", "truncated"):
            raise LogError("x", f"unexpected field {field!r} on /reward")
        if not NAME_RE.match(field):
            raise LogError("x", f"bad field name {field!r} on {topic}")
        return prefix + field

    dec = ChannelDecoder("x", topic, column)
    dec.fast_min = 1  # the fast path even for these few messages
    try:
        if fast:
            episode, fields = dec.decode(pa.array(messages, type=pa.large_binary()))
        else:
            episode, fields = dec.reference(messages)
    except LogError as err:
        return ("error", str(err))
    return (
        "ok",
        episode.tolist(),
        {k: [None if (v != v) else v for v in a.tolist()] for k, a in sorted(fields.items())},
        dec.fast_batches,
    )


@settings(max_examples=300, deadline=None)
@given(batch=payload_batches())
def test_the_fast_decoder_gives_the_reference_answer(batch: tuple[str, list[bytes]]) -> None:
    topic, messages = batch
    fast = _decode(topic, messages, fast=True)
    ref = _decode(topic, messages, fast=False)
    if fast[0] == "ok" and ref[0] == "ok":
        assert fast[:3] == ref[:3]
    else:
        assert fast == ref


def test_the_fast_decoder_takes_cvatool_files(tmp_path: Path, make_log) -> None:
    messages = [
        b'{"episode":0,"xc":12.5,"yc":null}',
        b'{"episode":3,"xc":-0,"yc":1e-7}',
        b'{"episode":-0,"xc":1E+400,"yc":-0.0}',
    ]
    fast = _decode("/obs/ball", messages, fast=True)
    assert fast[0] == "ok" and fast[3] == 1  # the fast path ran
    assert fast[:3] == _decode("/obs/ball", messages, fast=False)[:3]
    assert fast[1] == [0, 3, 0] and fast[2]["xc"] == [12.5, -0.0, float("inf")]

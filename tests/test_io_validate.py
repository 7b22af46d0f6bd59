"""Log layer checks at the library level: writers refuse what breaks the contract, readers
check across chunks, and a contract MCAP written by another tool reads as the table."""

from __future__ import annotations

import io as stdio
import json
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer
from typer.testing import CliRunner

from cvatool import io
from cvatool.cli import app
from cvatool.contract import Log
from cvatool.errors import LogError


def _log(**columns: object) -> Log:
    return Log(table=pd.DataFrame(columns))


@pytest.mark.parametrize(
    ("log", "suffix", "problem"),
    [
        (
            _log(**{"u.episode": [1.0]}),
            ".mcap",
            "column 'u.episode' clashes with the MCAP 'episode' field",
        ),
        (
            _log(**{"u.v": [np.inf]}),
            ".mcap",
            "column 'u.v' has an infinite value (row 0)",
        ),
        (
            _log(timestamp=[-5], **{"u.v": [1.0]}),
            ".mcap",
            "negative timestamps cannot be MCAP log times",
        ),
        (
            _log(**{"u v": [1.0]}),
            ".parquet",
            "bad column name 'u v' (expected u.<name>, y.<agent>.<name>, "
            "truth.<object>.<name>, timestamp, episode, reward, done or truncated)",
        ),
        (_log(**{"u.v": [1.0], "done": [1]}), ".parquet", "column 'done' is not bool (int64)"),
        (_log(**{"u.v": pd.Series([], dtype=float)}), ".mcap", "empty log (no rows)"),
        (
            _log(timestamp=[3, 2], **{"u.v": [1.0, 2.0]}),
            ".parquet",
            "timestamps not strictly increasing in episode 0 (row 1)",
        ),
        (_log(**{"u.v": [1.0]}), ".csv", "unknown output extension '.csv' (use .parquet or .mcap)"),
        (
            _log(**{"u.v": [1.0], "truncated": [True]}),
            ".parquet",
            "column 'truncated' needs a 'done' column beside it",
        ),
        (
            _log(**{"u.v": [1.0, 1.0], "done": [False, True], "truncated": [True, True]}),
            ".parquet",
            "column 'truncated' is true where 'done' is false (row 0)",
        ),
        (
            _log(**{"u.v": [1.0], "truth.ball.x": ["a"]}),
            ".parquet",
            "column 'truth.ball.x' is not numeric (str)",
        ),
    ],
)
def test_write_log_refuses(tmp_path: Path, log: Log, suffix: str, problem: str) -> None:
    out = tmp_path / f"x{suffix}"
    with pytest.raises(LogError) as info:
        io.write_log(log, out)
    assert str(info.value) == f"{out}: {problem}"
    assert list(tmp_path.iterdir()) == []


def test_truth_and_truncated_round_trip_through_parquet(tmp_path: Path) -> None:
    table = pd.DataFrame(
        {
            "episode": [0, 0, 1],
            "u.v": [1.0, 0.0, 1.0],
            "y.ball.xc": [np.nan, 3.0, 4.0],
            "done": [False, True, True],
            "truncated": [False, True, False],
            "truth.ball.x": [0.5, np.nan, -1.25],
            "truth.learner.theta": [0.1] * 3,
        }
    )
    io.write_log(Log(table=table), tmp_path / "x.parquet")
    back = io.read_log(tmp_path / "x.parquet")
    pd.testing.assert_frame_equal(back.table, table)
    schema = pq.read_schema(tmp_path / "x.parquet")
    assert schema.field("truncated").type == pa.bool_()
    assert schema.field("truth.ball.x").metadata == {b"unit": b"m"}
    assert schema.field("truth.learner.theta").metadata == {b"unit": b"rad"}
    # analysis selects u.* and y.*: the truth columns are not read
    sel = io.read_log(tmp_path / "x.parquet", columns=["u.*", "y.*"])
    assert [c for c in sel.table.columns if c.startswith("truth.")] == []
    assert sel.inputs == ["u.v"] and sel.agents == ["ball"]


def test_metadata_must_be_strings(tmp_path: Path) -> None:
    log = Log(table=pd.DataFrame({"u.v": [1.0]}), metadata={"k": 1})  # type: ignore[dict-item]
    with pytest.raises(LogError, match="metadata 'k' is not a str -> str entry"):
        io.write_log(log, tmp_path / "x.parquet")


def _unchecked(tmp_path: Path, table: pa.Table, suffix: str) -> Path:
    """``table`` as a Parquet or MCAP file written without cvatool's checks."""
    pq.write_table(table, tmp_path / "x.parquet")
    if suffix == ".parquet":
        return tmp_path / "x.parquet"
    # write_log would refuse it, so build the MCAP from an unchecked table
    from cvatool.io import mcap

    with open(tmp_path / "x.mcap", "wb") as f:
        mcap.write(Log(table=table.to_pandas()), f)
    return tmp_path / "x.mcap"


@pytest.mark.parametrize("suffix", [".parquet", ".mcap"])
def test_timestamps_are_checked_across_chunks(tmp_path: Path, suffix: str) -> None:
    # row 4 (third chunk) repeats the timestamp of row 3 (second chunk) in episode 1
    table = pa.table(
        {"timestamp": [10, 20, 30, 40, 40, 50], "episode": [0, 0, 0, 1, 1, 1], "u.v": [0.0] * 6}
    )
    chunks = io.iter_chunks(_unchecked(tmp_path, table, suffix), chunk_rows=2)
    assert len(next(chunks)) == 2 and len(next(chunks)) == 2
    with pytest.raises(
        LogError, match=r"timestamps not strictly increasing in episode 1 \(row 4\)"
    ):
        next(chunks)
    ok = table.set_column(0, "timestamp", pa.array([10, 20, 30, 40, 50, 60]))
    pq.write_table(ok, tmp_path / "ok.parquet")
    assert len(io.read_log(tmp_path / "ok.parquet").table) == 6


@pytest.mark.parametrize("suffix", [".parquet", ".mcap"])
@pytest.mark.parametrize(
    ("episodes", "problem"),
    [
        (
            [0, 0, 1, 1, 0, 0],
            "episode 0 appears again at row 4, after episode 1: each episode must "
            "be one block of consecutive rows",
        ),
        (
            [0, 1, 0, 1, 0, 1],
            "episode 0 appears again at row 2, after episode 1: the episodes alternate every row",
        ),
    ],
)
def test_episodes_must_be_blocks_of_rows(
    tmp_path: Path, suffix: str, episodes: list[int], problem: str
) -> None:
    table = pa.table({"timestamp": [10, 20, 30, 40, 50, 60], "episode": episodes, "u.v": [0.0] * 6})
    path = _unchecked(tmp_path, table, suffix)
    with pytest.raises(LogError, match=re.escape(problem)):
        io.read_log(path)
    # across chunks too, and on the way out
    with pytest.raises(LogError, match=re.escape(problem)):
        list(io.iter_chunks(path, chunk_rows=1))
    with pytest.raises(LogError, match=re.escape(problem)):
        io.write_log(Log(table=table.to_pandas()), tmp_path / "out.parquet")
    assert not (tmp_path / "out.parquet").exists()


def _foreign_mcap(messages: dict[str, list[tuple[int, dict[str, object]]]]) -> bytes:
    """An MCAP written with the plain mcap Writer, following CONTRACT 2 but not cvatool's extras."""
    buf = stdio.BytesIO()
    w = Writer(buf)
    w.start()
    ids = {}
    for topic in messages:
        sid = w.register_schema(topic, "jsonschema", b'{"type": "object"}')
        ids[topic] = w.register_channel(topic, "json", sid)
    steps = sorted({t for msgs in messages.values() for t, _ in msgs})
    for t in steps:
        for topic, msgs in messages.items():
            for tt, doc in msgs:
                if tt == t:
                    w.add_message(
                        ids[topic], log_time=t, publish_time=t, data=json.dumps(doc).encode()
                    )
    w.finish()
    return buf.getvalue()


def test_a_contract_mcap_from_another_writer(tmp_path: Path) -> None:
    path = tmp_path / "other.mcap"
    path.write_bytes(
        _foreign_mcap(
            {
                "/cmd": [(0, {"v": 1}), (5, {"v": -1}), (9, {"v": 0})],
                "/obs/ball": [(0, {"xc": 3.5}), (5, {"xc": None}), (9, {})],
                "/reward": [(0, {"reward": 1.0, "done": False}), (9, {"reward": 2, "done": True})],
                "/tf": [(0, {"x": 1})],
            }
        )
    )
    log = io.read_log(path)
    expected = pd.DataFrame(
        {
            "timestamp": np.array([0, 5, 9], dtype=np.int64),
            "episode": np.zeros(3, dtype=np.int64),
            "u.v": [1.0, -1.0, 0.0],
            "y.ball.xc": [3.5, np.nan, np.nan],
            "reward": [1.0, np.nan, 2.0],
            "done": [False, False, True],
        }
    )
    pd.testing.assert_frame_equal(log.table, expected)
    assert log.metadata == {}


@pytest.mark.parametrize(
    ("doc", "problem"),
    [
        ({"v": "fast"}, "column 'u.v': a message value is not a number"),
        ({"v": 1, "episode": 1.5}, "a message on /cmd has a non-integer episode"),
        ({"bad-name": 1}, "bad field name 'bad-name' on /cmd"),
    ],
)
def test_bad_messages(tmp_path: Path, doc: dict[str, object], problem: str) -> None:
    path = tmp_path / "bad.mcap"
    path.write_bytes(_foreign_mcap({"/cmd": [(0, {"v": 0}), (1, doc)]}))
    with pytest.raises(LogError) as info:
        io.read_log(path)
    assert str(info.value) == f"{path}: {problem}"


def test_salvage_after_a_corrupt_chunk(tmp_path: Path, make_log) -> None:
    io.write_log(make_log(rows=10000), tmp_path / "x.mcap")
    with open(tmp_path / "x.mcap", "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        chunks = sorted((c.chunk_start_offset, c.chunk_length) for c in summary.chunk_indexes)
        sequences = [m.sequence for _, _, m in reader.iter_messages()]
    assert len(chunks) == -(-10000 // 256)  # chunks of 256 steps
    data = bytearray((tmp_path / "x.mcap").read_bytes())
    offset, length = chunks[len(chunks) // 2]
    data[offset + length // 2 : offset + length // 2 + 20] = bytes(20)
    (tmp_path / "bad.mcap").write_bytes(bytes(data))
    problem = r"corrupt MCAP file after \d+ messages \(salvage mode reads them\)$"
    with pytest.raises(LogError, match=problem):
        io.read_log(tmp_path / "bad.mcap")
    log = io.read_log(tmp_path / "bad.mcap", salvage=True)
    rows = len(log.table)
    assert rows == 256 * (len(chunks) // 2)  # every chunk before the damaged one
    n = int(log.metadata[io.SALVAGED_KEY])
    assert n == sum(s < rows for s in sequences)  # cvatool writes the row number as sequence
    pd.testing.assert_frame_equal(log.table, make_log(rows=10000).table.iloc[:rows])
    whole = io.read_log(tmp_path / "x.mcap", salvage=True)
    assert io.SALVAGED_KEY not in whole.metadata


def test_convert_to_stdout_writes_parquet(tmp_path: Path, make_log) -> None:
    io.write_log(make_log(), tmp_path / "x.mcap")
    result = CliRunner().invoke(app, ["convert", str(tmp_path / "x.mcap"), "-"])
    assert result.exit_code == 0
    back = pq.read_table(pa.BufferReader(result.stdout_bytes)).to_pandas()
    pd.testing.assert_frame_equal(back, make_log().table)


@pytest.mark.parametrize(
    ("column", "expected"),
    [
        (pa.array([0, 1], pa.timestamp("ms")), [0, 1_000_000]),
        (pa.array([0, 1], pa.timestamp("ns", tz="UTC")), [0, 1]),
        (pa.array([5, 6], pa.uint32()), [5, 6]),
        (
            pa.array([2**63 + 5, 2**63 + 6], pa.uint64()),
            "column 'timestamp' is out of the int64 range",
        ),
    ],
)
def test_timestamp_column_types(tmp_path: Path, column: pa.Array, expected: object) -> None:
    path = tmp_path / "t.parquet"
    pq.write_table(pa.table({"timestamp": column, "u.v": [1.0, 2.0]}), path)
    if isinstance(expected, str):
        with pytest.raises(LogError) as info:
            io.read_log(path)
        assert str(info.value) == f"{path}: {expected}"
    else:
        got = io.read_log(path).table["timestamp"]
        assert got.dtype == np.int64 and got.tolist() == expected


def test_stdin_can_be_opened_twice(make_log, monkeypatch: pytest.MonkeyPatch) -> None:
    from cvatool.io import _detect, parquet

    buf = stdio.BytesIO()
    parquet.write(make_log(), buf)

    class FakeStdin:
        buffer = stdio.BytesIO(buf.getvalue())

    monkeypatch.setattr(_detect, "_stdin", [])
    monkeypatch.setattr("sys.stdin", FakeStdin())
    cols, _ = io.read_columns("-")
    assert cols == list(make_log().table.columns)
    pd.testing.assert_frame_equal(io.read_log("-").table, make_log().table)


def test_reading_an_infinite_value_names_the_column_and_row(tmp_path) -> None:
    import pandas as pd

    from cvatool import io
    from cvatool.errors import LogError

    path = tmp_path / "inf.parquet"
    pd.DataFrame({"u.a": [0.0, 1.0, -np.inf], "y.o.f": [1.0, np.nan, 2.0]}).to_parquet(path)
    with pytest.raises(LogError, match=r"column 'u.a' has an infinite value \(row 2\)$"):
        io.read_log(path)
    with pytest.raises(LogError, match="infinite"):
        list(io.iter_chunks(path, chunk_rows=2))

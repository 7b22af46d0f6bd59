"""Log layer round trips: Parquet <-> MCAP <-> table lose nothing (CONTRACT 1 and 2)."""

from __future__ import annotations

import io as stdio
import json
from pathlib import Path
from typing import Any

import jsonschema
import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader

from cvatool import errors as io_errors
from cvatool import io
from cvatool.contract import Log
from cvatool.errors import LogError

NAMES = st.from_regex(r"[A-Za-z0-9_]{1,8}", fullmatch=True)
VALUES = st.one_of(
    st.just(float("nan")), st.floats(allow_nan=False, allow_infinity=False, width=64)
)


@st.composite
def logs(draw: st.DrawFn) -> Log:
    """Contract logs with NaN, several episodes, odd agent and field names."""
    rows = draw(st.integers(1, 12))
    inputs = draw(st.lists(NAMES.filter(lambda n: n != "episode"), max_size=3, unique=True))
    agents = draw(st.lists(NAMES, min_size=0 if inputs else 1, max_size=3, unique=True))
    table: dict[str, object] = {}
    episode = np.sort(np.array(draw(st.lists(st.integers(-3, 3), min_size=rows, max_size=rows))))
    if draw(st.booleans()):
        # per-episode increasing timestamps, restarting (possibly at the same value) each episode
        start = draw(st.integers(0, 10**12))
        steps = np.array(draw(st.lists(st.integers(1, 10**9), min_size=rows, max_size=rows)))
        ts = np.zeros(rows, dtype=np.int64)
        for e in np.unique(episode):
            sel = episode == e
            ts[sel] = start + np.cumsum(steps[sel])
        table["timestamp"] = ts
    if draw(st.booleans()) or len(np.unique(episode)) > 1:
        table["episode"] = episode.astype(np.int64)
    column = st.lists(VALUES, min_size=rows, max_size=rows)
    for name in inputs:
        table[f"u.{name}"] = np.array(draw(column))
    for agent in agents:
        for field in draw(st.lists(NAMES, min_size=1, max_size=3, unique=True)):
            table[f"y.{agent}.{field}"] = np.array(draw(column))
    if draw(st.booleans()):
        table["reward"] = np.array(draw(column))
    if draw(st.booleans()):
        table["done"] = np.array(draw(st.lists(st.booleans(), min_size=rows, max_size=rows)))
    meta = draw(st.dictionaries(st.text(max_size=5), st.text(max_size=5), max_size=3))
    return Log(table=pd.DataFrame(table), metadata=meta)


@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(log=logs())
def test_parquet_mcap_parquet_loses_nothing(tmp_path: Path, log: Log) -> None:
    io.write_log(log, tmp_path / "a.parquet")
    first = io.read_log(tmp_path / "a.parquet")
    io.write_log(first, tmp_path / "b.mcap")
    second = io.read_log(tmp_path / "b.mcap")
    pd.testing.assert_frame_equal(second.table, first.table)
    assert second.metadata == first.metadata == {"cvatool.contract": "1", **log.metadata}
    io.write_log(second, tmp_path / "c.parquet")
    third = io.read_log(tmp_path / "c.parquet")
    pd.testing.assert_frame_equal(third.table, first.table)
    assert third.metadata == first.metadata
    assert "episode" in first.table.columns and first.table["episode"].dtype == np.int64
    assert ("timestamp" in second.table.columns) == ("timestamp" in log.table.columns)


def test_read_log_gives_contract_dtypes(tmp_path: Path, make_log) -> None:
    log = make_log(timestamps=False)
    table = log.table.drop(columns=["episode"]).astype({"u.v": np.int32})
    io.write_log(Log(table=table), tmp_path / "x.parquet")
    got = io.read_log(tmp_path / "x.parquet").table
    assert list(got.columns)[:2] == ["episode", "u.v"]
    assert (got["episode"] == 0).all() and got["episode"].dtype == np.int64
    assert got["u.v"].dtype == np.float64 and got["done"].dtype == bool


def test_mcap_read_by_the_plain_mcap_reader(tmp_path: Path, make_log) -> None:
    log = make_log()
    io.write_log(log, tmp_path / "x.mcap")
    with open(tmp_path / "x.mcap", "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        topics = {c.topic for c in summary.channels.values()}
        assert topics == {"/cmd", "/obs/ball", "/reward"}
        assert all(c.message_encoding == "json" for c in summary.channels.values())
        assert all(s.encoding == "jsonschema" for s in summary.schemas.values())
        assert summary.statistics is not None and summary.statistics.message_count == 3 * 12
        got: dict[str, list[tuple[int, Any]]] = {t: [] for t in topics}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            doc = json.loads(message.data)
            assert schema is not None
            jsonschema.validate(doc, json.loads(schema.data))
            got[channel.topic].append((message.log_time, doc))
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    t = log.table
    assert [lt for lt, _ in got["/cmd"]] == t["timestamp"].tolist()
    assert [d["episode"] for _, d in got["/obs/ball"]] == t["episode"].tolist()
    xc = [np.nan if d["xc"] is None else d["xc"] for _, d in got["/obs/ball"]]
    np.testing.assert_array_equal(xc, t["y.ball.xc"].to_numpy())
    assert [d["done"] for _, d in got["/reward"]] == t["done"].tolist()
    assert meta["cvatool"] == {"cvatool.contract": "1", "origin": "test"}


def test_written_messages_follow_the_static_schemas(tmp_path: Path, make_log) -> None:
    io.write_log(make_log(), tmp_path / "x.mcap")
    static = {k: io.load_schema(f"log_{k}") for k in ("cmd", "obs", "reward")}
    for schema in static.values():
        jsonschema.Draft202012Validator.check_schema(schema)
    seen = set()
    with open(tmp_path / "x.mcap", "rb") as f:
        for record, channel, message in make_reader(f).iter_messages():
            kind = channel.topic.split("/")[1]
            assert record is not None
            embedded = json.loads(record.data)
            jsonschema.Draft202012Validator.check_schema(embedded)
            doc = json.loads(message.data)
            jsonschema.validate(doc, embedded)
            jsonschema.validate(doc, static[kind])
            # every field the embedded schema allows, the static schema allows too
            sample = {"integer": 0, "boolean": True}
            for name, rule in embedded["properties"].items():
                value = sample.get(rule["type"], 1.5) if isinstance(rule["type"], str) else None
                jsonschema.validate({name: value}, static[kind])
            seen.add(kind)
    assert seen == {"cmd", "obs", "reward"}


def test_static_schemas_reject_bad_messages() -> None:
    obs = io.load_schema("log_obs")
    reward = io.load_schema("log_reward")
    for bad, schema in [
        ({"episode": 0, "xc": "12"}, obs),
        ({"episode": 0.5}, obs),
        ({"bad-name": 1.0}, obs),
        ({"done": 1}, reward),
        ({"reward": 0.0, "extra": 1}, reward),
    ]:
        with pytest.raises(jsonschema.ValidationError):
            jsonschema.validate(bad, schema)


def test_synthesized_timestamps_are_not_invented_on_reading(tmp_path: Path, make_log) -> None:
    log = make_log(timestamps=False)
    io.write_log(log, tmp_path / "x.mcap")
    with open(tmp_path / "x.mcap", "rb") as f:
        times = [m.log_time for _, _, m in make_reader(f).iter_messages(log_time_order=False)]
    assert times[::3] == [i * 100_000_000 for i in range(12)]
    back = io.read_log(tmp_path / "x.mcap")
    assert "timestamp" not in back.table.columns
    pd.testing.assert_frame_equal(back.table, log.table)


def test_parquet_file_metadata_and_units(tmp_path: Path, make_log) -> None:
    io.write_log(make_log(), tmp_path / "x.parquet")
    pf = pq.ParquetFile(tmp_path / "x.parquet")
    schema = pf.schema_arrow
    assert schema.metadata[b"cvatool.contract"] == b"1"
    assert schema.metadata[b"origin"] == b"test"
    units = {f.name: (f.metadata or {}).get(b"unit") for f in schema}
    assert units["y.ball.xc"] == b"pixels" and units["u.v"] == b"unitless"
    assert units["timestamp"] == b"ns" and units["episode"] is None
    assert pf.metadata.row_group(0).column(0).compression == "ZSTD"


@pytest.mark.parametrize("suffix", [".parquet", ".mcap"])
def test_iter_chunks_streams_the_same_table(tmp_path: Path, make_log, suffix: str) -> None:
    log = make_log(rows=50, episodes=3)
    io.write_log(log, tmp_path / f"x{suffix}")
    chunks = list(io.iter_chunks(tmp_path / f"x{suffix}", ["y.ball.x*"], chunk_rows=7))
    assert [len(c) for c in chunks] == [7] * 7 + [1]
    whole = pd.concat(chunks, ignore_index=True)
    keep = ["timestamp", "episode", "y.ball.xc", "reward", "done"]
    pd.testing.assert_frame_equal(whole, log.table[keep])
    selected = io.read_log(tmp_path / f"x{suffix}", columns=["u.*"])
    assert list(selected.table.columns) == [
        "timestamp",
        "episode",
        "u.v",
        "u.phi",
        "reward",
        "done",
    ]
    cols, meta = io.read_columns(tmp_path / f"x{suffix}")
    assert cols == list(log.table.columns) and meta["origin"] == "test"


def test_stdin_is_read_by_content(make_log, monkeypatch: pytest.MonkeyPatch) -> None:
    buf = stdio.BytesIO()
    log = make_log()
    from cvatool.io import mcap

    mcap.write(log, buf)
    monkeypatch.setattr("cvatool.io._detect.read_stdin", lambda: buf.getvalue())
    pd.testing.assert_frame_equal(io.read_log("-").table, log.table)


def test_format_is_found_by_content_not_extension(tmp_path: Path, make_log) -> None:
    log = make_log()
    io.write_log(log, tmp_path / "x.mcap")
    (tmp_path / "x.mcap").rename(tmp_path / "really_mcap.parquet")
    pd.testing.assert_frame_equal(io.read_log(tmp_path / "really_mcap.parquet").table, log.table)


def test_selection_helpers() -> None:
    cols = ["timestamp", "episode", "u.v", "u.phi", "y.ball.xc", "y.ball.yc", "y.goal.xl"]
    assert io.column_globs() is None
    assert io.column_globs(agent="ball") == ["u.*", "y.ball.*"]
    assert io.column_globs(inputs="u.v", outputs="y.*.xc,y.goal.*") == ["u.v", "y.*.xc", "y.goal.*"]
    sel = io.select("x", cols, inputs="u.v", agent="goal", outputs="y.*.xc")
    assert sel.inputs == ["u.v"] and sel.outputs == ["y.ball.xc", "y.goal.xl"]
    assert sel.agents == ["ball", "goal"]
    assert io.select("x", cols).columns == cols[2:]
    with pytest.raises(LogError, match=r"^x: no agent 'cat' \(agents: ball, goal\)$"):
        io.select("x", cols, agent="cat")
    with pytest.raises(LogError, match=r"^x: no input column matches 'u.w'$"):
        io.select("x", cols, inputs="u.w")


def test_atomic_outputs_leave_nothing_on_failure(tmp_path: Path) -> None:
    target = tmp_path / "out.json"
    with pytest.raises(RuntimeError), io.atomic_output(target) as tmp:
        tmp.write_text("partial")
        raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ValueError):
        io.write_json_atomic(target, {"x": float("nan")})
    assert list(tmp_path.iterdir()) == []
    io.write_json_atomic(target, {"a": np.arange(2), "b": np.float64(0.5)})
    assert json.loads(target.read_text()) == {"a": [0, 1], "b": 0.5}
    frame = pd.DataFrame({"agent": ["ball"], "n": [2]})
    for suffix in (".csv", ".jsonl", ".parquet"):
        io.write_table(frame, tmp_path / f"t{suffix}", metadata={"k": "v"})
    assert pq.ParquetFile(tmp_path / "t.parquet").schema_arrow.metadata[b"k"] == b"v"
    assert (tmp_path / "t.jsonl").read_text().strip() == '{"agent":"ball","n":2}'
    with pytest.raises(LogError, match="unknown table extension"):
        io.write_table(frame, tmp_path / "t.xlsx")
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "out.json",
        "t.csv",
        "t.jsonl",
        "t.parquet",
    ]


def test_the_schemas_are_package_data_read_with_importlib_resources() -> None:
    # From the installed package, not from a folder beside the source tree.
    for name in io.SCHEMAS:
        schema = io.load_schema(name)
        assert schema["$schema"].startswith("https://json-schema.org/")
    with pytest.raises(io_errors.OptionError):
        io.load_schema("nothing")

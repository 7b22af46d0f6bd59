"""ROS bags and foreign MCAPs on the command line: inspect, convert --map, and bad input.

The two real bags in tests/data/ros2 have known content (see its README):
sums of twist.linear.x 28 and 29, an all-zero twist, header stamps lagging
log times by about 7.7 ms and 0.6 ms.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from conftest import shared_path
from typer.testing import CliRunner

from cvatool.cli import app
from cvatool.io.foreign import _synth

runner = CliRunner()
DATA = Path(__file__).parent / "data" / "ros2"
ONE = DATA / "cmd_vel_only.mcap"
TWO = DATA / "cmd_vel_only_2.mcap"
TWIST = [f"twist.{a}.{c}" for a in ("linear", "angular") for c in "xyz"]


def _ok(args: list[str]) -> str:
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    return result.stdout


def _error(args: list[str], code: int = 1) -> str:
    result = runner.invoke(app, args)
    assert result.exit_code == code, result.output
    assert "Traceback" not in result.output
    if code == 1:
        assert result.stderr.startswith("cvatool: error: ")
        assert result.stderr.count("\n") == 1
    return result.stderr


def test_inspect_lists_the_topics_of_the_real_bags() -> None:
    docs = [
        json.loads(line) for line in _ok(["inspect", "--json", str(ONE), str(TWO)]).splitlines()
    ]
    one, two = docs
    assert one["format"] == two["format"] == "ROS 2 MCAP"
    assert [(t["topic"], t["count"]) for t in one["topics"]] == [("/vehicle/cmd_vel", 51)]
    assert [(t["topic"], t["count"]) for t in two["topics"]] == [
        ("/scaled/cmd_vel", 50),
        ("/vehicle/cmd_vel", 50),
    ]
    for t in one["topics"] + two["topics"]:
        assert t["type"] == "geometry_msgs/msg/TwistStamped"
        assert t["encoding"] == "cdr"
        assert t["stamp"] == "header.stamp"
        assert t["period_s"] == pytest.approx(0.020, abs=0.0005)
    lags = {t["topic"]: t["stamp_lag_median_s"] for t in two["topics"]}
    assert lags["/scaled/cmd_vel"] == pytest.approx(0.0077, abs=0.0002)
    assert lags["/vehicle/cmd_vel"] == pytest.approx(0.0006, abs=0.0001)


def test_inspect_fields_and_uneven_log_times() -> None:
    out = _ok(["inspect", "--fields", str(ONE)])
    for field in TWIST + ["header.stamp.sec", "header.stamp.nanosec"]:
        assert field in out
    assert "frame_id" not in out  # a string: not a field --map can name
    result = runner.invoke(app, ["inspect", "--stamp", "log", str(ONE)])
    assert result.exit_code == 0
    assert "uneven /vehicle/cmd_vel (log_time): period 20 ms, jitter p99" in result.stderr
    assert runner.invoke(app, ["inspect", str(ONE)]).stderr == ""  # header stamps are even


@pytest.mark.parametrize(
    ("topic", "total"), [("/scaled/cmd_vel", 28.0), ("/vehicle/cmd_vel", 29.0)]
)
def test_convert_a_real_bag_keeps_every_message(topic: str, total: float, tmp_path: Path) -> None:
    out = tmp_path / "log.parquet"
    _ok(["convert", str(TWO), str(out), "--map", f"y.robot.v={topic}:twist.linear.x"])
    table = pq.read_table(out)
    assert table.num_rows == 50  # one tick per message of the (default) clock topic
    assert sum(table.column("y.robot.v").to_pylist()) == total
    meta = json.loads(table.schema.metadata[b"cvatool.mapping"])
    assert meta["columns"]["y.robot.v"]["topic"] == topic
    assert meta["grid"]["clock"] == topic


def test_all_zero_twist(tmp_path: Path) -> None:
    out = tmp_path / "log.parquet"
    maps = [a for i, f in enumerate(TWIST) for a in ("--map", f"y.robot.f{i}=/vehicle/cmd_vel:{f}")]
    _ok(["convert", str(ONE), str(out), *maps, "--map", "u.v=/vehicle/cmd_vel:twist.linear.x"])
    values = pq.read_table(out).drop(["timestamp", "episode"]).to_pandas().to_numpy()
    assert values.shape == (51, 7)
    assert not np.isnan(values).any() and (values == 0).all()


def test_inspect_through_a_mapping_and_map_file(tmp_path: Path) -> None:
    spec = tmp_path / "map.toml"
    spec.write_text(
        'rate = 50\nstamp = "log"\n[map]\n"u.v" = "/scaled/cmd_vel:twist.linear.x"\n'
        '"y.robot.v" = "/vehicle/cmd_vel:twist.linear.x"\n'
    )
    doc = json.loads(_ok(["inspect", "--json", "--map-file", str(spec), str(TWO)]))
    meta = json.loads(doc["metadata"]["cvatool.mapping"])
    assert meta["stamp"] == "log" and meta["grid"]["rate_hz"] == 50.0
    assert meta["map_file"] == "map.toml"
    assert {c["name"] for c in doc["columns"]} == {"u.v", "y.robot.v"}
    doc = json.loads(_ok(["inspect", "--json", "--map-file", str(spec), "--rate", "25", str(TWO)]))
    assert json.loads(doc["metadata"]["cvatool.mapping"])["grid"]["rate_hz"] == 25.0


def test_synthetic_bags_convert_on_the_command_line(tmp_path: Path) -> None:
    rec = _synth.simulate(seconds=6.0, seed=1)
    maps = [a for pair in _synth.MAPPING for a in ("--map", pair)]
    for bag in (
        _synth.write_rosbag2(rec, tmp_path / "b2"),
        _synth.write_rosbag2(rec, tmp_path / "b3", storage="sqlite3"),
        _synth.write_rosbag1(rec, tmp_path / "b1.bag"),
    ):
        out = tmp_path / f"{bag.stem}.parquet"
        _ok(["convert", str(bag), str(out), *maps, "--rate", "10"])
        t = pq.read_table(out).to_pandas()
        np.testing.assert_array_equal(t["timestamp"], rec.grid_time)
        np.testing.assert_array_equal(t[["y.robot.x", "y.robot.y"]], rec.grid_y)


# -- bad input: one line, no traceback, no output -----------------------------------------


def _refused(args: list[str], out: Path, needle: str, code: int = 1) -> None:
    err = _error(args, code)
    assert needle in err, err
    assert not out.exists()


def test_unknown_topic_and_field(tmp_path: Path) -> None:
    out = tmp_path / "x.parquet"
    base = ["convert", str(TWO), str(out), "--map"]
    _refused([*base, "u.v=/scaled/cmd_vell:twist.linear.x"], out,
             f"{TWO}: no topic /scaled/cmd_vell; did you mean /scaled/cmd_vel? "
             "(topics: /scaled/cmd_vel, /vehicle/cmd_vel)")  # fmt: skip
    _refused([*base, "u.v=/scaled/cmd_vel:twist.linar.x"], out,
             "geometry_msgs/msg/Twist has no field 'linar'); numeric fields: header.stamp.sec, "
             "header.stamp.nanosec, twist.linear.x")  # fmt: skip
    _refused([*base, "u.v=/scaled/cmd_vel:header.frame_id"], out,
             "header.frame_id is a string, not a number")  # fmt: skip


def test_a_ros_bag_without_map_says_how_to_see_its_fields(tmp_path: Path) -> None:
    out = tmp_path / "x.parquet"
    need = f"{TWO}: a ROS 2 bag (MCAP): its topics need a mapping onto columns; give --map "
    hint = f"COLUMN=TOPIC:FIELD (list the fields: cvatool inspect --fields {TWO})"
    _refused(["convert", str(TWO), str(out)], out, need + hint)


@pytest.mark.parametrize(
    ("pair", "needle"),
    [
        ("v=/scaled/cmd_vel:twist.linear.x", "not in the contract's form"),
        ("y.robot=/scaled/cmd_vel:twist.linear.x", "not in the contract's form"),
        ("u.v=/scaled/cmd_vel", "is not COLUMN=TOPIC:FIELD"),
    ],
)
def test_bad_column_is_a_usage_error(pair: str, needle: str, tmp_path: Path) -> None:
    out = tmp_path / "x.parquet"
    _refused(["convert", str(TWO), str(out), "--map", pair], out, needle, code=2)


def test_time_options_need_a_mapping() -> None:
    assert "--rate needs --map or --map-file" in _error(
        ["convert", str(TWO), "x.parquet", "--rate", "5"], 2
    )


def _mcap(path: Path, channels: list[tuple[str, str, str, bytes]], data: bytes = b"{}") -> Path:
    """An MCAP (profile "") with one message per channel: (topic, encoding, schema enc, schema)."""
    from mcap.writer import Writer

    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="", library="test")
        for i, (topic, enc, schema_enc, schema) in enumerate(channels):
            sid = w.register_schema(f"s{i}", schema_enc, schema) if schema_enc else 0
            cid = w.register_channel(topic, enc, sid)
            w.add_message(cid, log_time=1000 + i, publish_time=1000 + i, data=data)
        w.finish()
    return path


def test_unsupported_encoding_and_missing_definition(tmp_path: Path) -> None:
    out = tmp_path / "x.parquet"
    bag = _mcap(tmp_path / "p.mcap", [("/pose", "protobuf", "protobuf", b"\x00")])
    _refused(["convert", str(bag), str(out), "--map", "u.v=/pose:x"], out,
             "topic /pose has message encoding 'protobuf', which cvatool cannot decode "
             "(it reads cdr, ros1, json)")  # fmt: skip
    bag = _mcap(tmp_path / "c.mcap", [("/odom", "cdr", "", b"")])
    _refused(
        ["convert", str(bag), str(out), "--map", "u.v=/odom:x"],
        out,
        "the message definition of topic /odom (no schema) is missing from the file",
    )


def test_missing_definition_of_a_custom_type_in_a_rosbag2(tmp_path: Path) -> None:
    import sqlite3

    from rosbags.rosbag2 import StoragePlugin, Writer

    bag = tmp_path / "custom"
    with Writer(bag, version=9, storage_plugin=StoragePlugin.SQLITE3) as w:
        conn = w.add_connection("/mine", "my_msgs/msg/Thing", msgdef="float64 x", rihs01="RIHS01_0")
        w.write(conn, 1000, b"\x00\x01\x00\x00" + bytes(8))
    with sqlite3.connect(bag / "custom.db3") as db:  # as bags before ROS 2 Iron: no definitions
        db.execute("DELETE FROM message_definitions")
    out = tmp_path / "x.parquet"
    _refused(["convert", str(bag), str(out), "--map", "u.v=/mine:x"], out,
             "the message definition of my_msgs/msg/Thing (topic /mine) is missing from the "
             "file, and it is not a standard ROS message type")  # fmt: skip


def test_a_mapped_topic_without_messages(tmp_path: Path) -> None:
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    bag = tmp_path / "quiet"
    rec = _synth.simulate(seconds=1.0)
    raws = _synth.raw_cdr("twist", rec.cmd.stamp, rec.cmd.a, rec.cmd.b)
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        cmd = w.add_connection("/cmd_vel", _synth.CMD_TYPE, typestore=ts)
        w.add_connection("/silent", _synth.OBS_TYPE, typestore=ts)
        for t, raw in zip(rec.cmd.log_time, raws, strict=True):
            w.write(cmd, int(t), raw)
    out = tmp_path / "x.parquet"
    _refused(["convert", str(bag), str(out), "--map", "u.v=/cmd_vel:twist.linear.x",
              "--map", "y.a.x=/silent:point.x"], out,
             "mapped topic /silent has no messages")  # fmt: skip


def test_json_mcap_field_errors_list_the_numeric_fields(tmp_path: Path) -> None:
    out = tmp_path / "x.parquet"
    schema = json.dumps({"type": "object", "properties": {
        "x": {"type": "number"}, "name": {"type": "string"},
        "pose": {"type": "object", "properties": {"y": {"type": "number"}}}}}).encode()  # fmt: skip
    bag = _mcap(tmp_path / "j.mcap", [("/obj", "json", "jsonschema", schema)], b'{"x": 1}')
    _refused(["convert", str(bag), str(out), "--map", "y.a.x=/obj:name"], out,
             "'name' is not a number); numeric fields: x, pose.y")  # fmt: skip
    _refused(["convert", str(bag), str(out), "--map", "y.a.x=/obj:z"], out,
             "the schema has no field 'z'")  # fmt: skip


def test_a_truncated_bag(tmp_path: Path) -> None:
    rec = _synth.simulate(seconds=20.0)
    folder = _synth.write_rosbag2(rec, tmp_path / "b")
    data = (folder / "b.mcap").read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    out = tmp_path / "x.parquet"
    maps = [a for pair in _synth.MAPPING for a in ("--map", pair)]
    err = _error(["convert", str(cut), str(out), *maps])
    assert err.startswith(f"cvatool: error: {cut}: ")
    assert not out.exists()


def test_a_bag_on_stdin(tmp_path: Path) -> None:
    out = tmp_path / "x.parquet"
    args = ["convert", "-", str(out), "--map", "y.robot.v=/scaled/cmd_vel:twist.linear.x"]
    result = runner.invoke(app, args, input=TWO.read_bytes())
    assert result.exit_code == 0, result.output
    assert sum(pq.read_table(out).column("y.robot.v").to_pylist()) == 28.0
    rec = _synth.simulate(seconds=3.0)
    bag = _synth.write_rosbag1(rec, tmp_path / "b.bag")
    args = ["inspect", "--json", "-"]
    result = runner.invoke(app, args, input=bag.read_bytes())
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    assert doc["format"] == "ROS 1 bag"
    assert [t["count"] for t in doc["topics"]] == [len(rec.cmd.stamp), len(rec.obs.stamp)]
    assert [t["type"] for t in doc["topics"]] == [
        "geometry_msgs/TwistStamped",
        "geometry_msgs/PointStamped",
    ]


def test_an_uneven_contract_log_is_no_longer_silent(tmp_path: Path) -> None:
    """10 % of the steps 0.24 ms or 60 ms apart used to pass as a plain '47.8 Hz'."""
    import pandas as pd

    from cvatool import io
    from cvatool.contract import Log

    rng = np.random.default_rng(0)
    d = np.full(999, 20_000_000)
    odd = rng.choice(999, 100, replace=False)
    d[odd[:50]], d[odd[50:]] = 240_000, 60_000_000
    t = np.r_[0, np.cumsum(d)]
    path = tmp_path / "uneven.parquet"
    io.write_log(Log(pd.DataFrame({"timestamp": t, "u.v": rng.normal(size=1000)})), path)
    result = runner.invoke(app, ["inspect", str(path)])
    assert result.exit_code == 0
    assert result.stderr == (
        f"cvatool: warning: {path}: uneven timestamps: period 20 ms, jitter p99 40 ms "
        "(over 10 % of the period), 100 dropped ticks\n"
    )


def test_every_conformance_file_with_messages_lists_its_topic() -> None:
    from cvatool import io
    from cvatool.io.foreign import LogTopics

    listed = 0
    for path in sorted(shared_path("data", "mcap-conformance").glob("*/*.mcap")):
        expected = 10 if path.parent.name == "TenMessages" else 1
        if path.parent.name not in ("OneMessage", "TenMessages", "OneSchemalessMessage"):
            continue
        got = io.describe(path)
        assert isinstance(got, LogTopics), path
        assert [t.timing.count for t in got.topics] == [expected], path
        listed += 1
    assert listed > 300


# -- every reading command takes the mapping ----------------------------------------------


@pytest.fixture(scope="module")
def plant_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    rec = _synth.simulate(seconds=40.0, seed=5)
    return _synth.write_rosbag2(rec, tmp_path_factory.mktemp("plant") / "bag")


def _maps(*extra: str) -> list[str]:
    return [a for pair in _synth.MAPPING for a in ("--map", pair)] + list(extra)


def test_identify_classify_predict_read_a_bag(plant_bag: Path, tmp_path: Path) -> None:
    converted = tmp_path / "log.parquet"
    _ok(["convert", str(plant_bag), str(converted), *_maps("--rate", "10")])
    from_bag = [json.loads(x) for x in _ok(
        ["identify", "--json", str(plant_bag), *_maps("--rate", "10")]).splitlines()]  # fmt: skip
    from_log = [json.loads(x) for x in _ok(["identify", "--json", str(converted)]).splitlines()]
    assert len(from_bag) == 1 and from_bag[0]["n"] == _synth.TRUE_ORDER
    for key in ("n", "l", "theta", "noise_covariance", "canonical_correlations"):
        assert from_bag[0][key] == from_log[0][key], key
    out = tmp_path / "models"
    _ok(["identify", str(plant_bag), "-o", str(out), *_maps("--rate", "10")])
    rows = [json.loads(x) for x in _ok(
        ["classify", "--json", str(plant_bag), *_maps("--rate", "10")]).splitlines()]  # fmt: skip
    assert [(r["agent"], r["n"]) for r in rows] == [("robot", _synth.TRUE_ORDER)]
    table = tmp_path / "pred.parquet"
    _ok(["predict", str(out / "robot.json"), str(plant_bag), "-o", str(table),
         *_maps("--rate", "10")])  # fmt: skip
    assert pq.read_table(table).num_rows == 800


def test_identify_without_map_gives_the_hint_in_batch_mode_too(plant_bag: Path) -> None:
    for jobs in ("1", "2"):
        result = runner.invoke(app, ["identify", "--jobs", jobs, str(plant_bag), str(plant_bag)])
        assert result.exit_code == 1
        lines = result.stderr.splitlines()
        assert len(lines) == 2 and all("give --map COLUMN=TOPIC:FIELD" in x for x in lines)


def test_learn_offline_from_a_foreign_mcap(tmp_path: Path) -> None:
    """Commands, discrete labels and rewards on their own topics, one tick per observation."""
    rng = np.random.default_rng(0)
    actions = [(1, 0), (1, 1), (1, -1), (0, 0), (-1, 0), (-1, 1), (-1, -1)]
    cmd, obs, rew, s = [], [], [], 0
    for i in range(300):
        t = i * 100_000_000
        v, phi = actions[int(rng.integers(7))]
        obs.append((t, {"s": s}))
        cmd.append((t, {"v": v, "phi": phi}))
        s = (s + v + 1) % 3
        rew.append((t + 50_000_000, {"r": float(s == 2), "d": i % 100 == 99}))
    bag = tmp_path / "rl.mcap"
    from test_ros_align import _json_mcap

    _json_mcap(bag, {"/obs": obs, "/cmd": cmd, "/rew": rew})
    q = tmp_path / "q.parquet"
    out = _ok(["learn", "--offline", str(bag), "--state", "discrete", "--agents", "ball",
               "--map", "u.v=/cmd:v", "--map", "u.phi=/cmd:phi", "--map", "y.ball.s=/obs:s",
               "--map", "reward=/rew:r", "--map", "done=/rew:d", "--clock", "/obs",
               "-o", str(q), "--json"])  # fmt: skip
    doc = json.loads(out)
    assert doc["mode"] == "offline" and doc["coverage"]["states"] == 3
    assert doc["coverage"]["transitions"] > 250 and q.exists()
    err = _error(["learn", "--task", "shoot", "--map", "u.v=/cmd:v", "-o", str(q)], 2)
    assert "it goes with --offline" in err

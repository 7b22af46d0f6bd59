"""Foreign logs through a mapping: the aligned table against a plain reference loop.

The synthetic recordings (cvatool.io.foreign._synth) come from a known LTI
plant; every format rosbags writes (ROS 2 MCAP, rosbag2 .db3, ROS 1) and a
JSON MCAP must give the same table, equal to what a per-tick loop over the
messages computes, whatever the batch size the stream is cut into.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from cvatool.contract import Log
from cvatool.errors import LogError, MappingError
from cvatool.ident import Identification, identify_log
from cvatool.io._timing import timing_of
from cvatool.io.foreign import MAPPING_KEY, ForeignReader, _synth
from cvatool.io.mapping import Mapping

JSON_MAPPING = [
    "u.v=/cmd_vel:linear.x",
    "u.w=/cmd_vel:angular.z",
    "y.robot.x=/tracker/point:x",
    "y.robot.y=/tracker/point:y",
]


def _write(kind: str, rec: _synth.Recording, tmp: Path) -> tuple[Path, list[str]]:
    if kind == "mcap":
        return _synth.write_rosbag2(rec, tmp / "bag_mcap"), _synth.MAPPING
    if kind == "db3":
        return _synth.write_rosbag2(rec, tmp / "bag_db3", storage="sqlite3"), _synth.MAPPING
    if kind == "bare-mcap":
        folder = _synth.write_rosbag2(rec, tmp / "bag_bare")
        return folder / "bag_bare.mcap", _synth.MAPPING
    if kind == "ros1":
        return _synth.write_rosbag1(rec, tmp / "bag.bag"), _synth.MAPPING
    return _synth.write_json_mcap(rec, tmp / "foxglove.mcap"), JSON_MAPPING


def _read(path: Path, mapping: Mapping, batch: int = 65536) -> pd.DataFrame:
    with ForeignReader(path, mapping) as r:
        import pyarrow as pa

        table = pa.Table.from_batches(list(r.batches(batch)), schema=r.schema)
    frame: pd.DataFrame = table.to_pandas()
    return frame


def reference(
    streams: dict[str, list[tuple[int, dict[str, float]]]],
    columns: list[tuple[str, str, str]],
    *,
    rate: float | None = None,
    clock: str | None = None,
    max_age_ns: int,
    gap_ns: int,
) -> pd.DataFrame:
    """The aligned table by plain loops: per tick, the latest message at or before it."""
    stamps = sorted(s for msgs in streams.values() for s, _ in msgs)
    episodes = [[stamps[0], stamps[0]]]
    for s in stamps[1:]:
        if s - episodes[-1][1] > gap_ns:
            episodes.append([s, s])
        else:
            episodes[-1][1] = s
    rows = []
    for e, (start, end) in enumerate(episodes):
        if clock is not None:
            ticks = sorted({s for s, _ in streams[clock] if start <= s <= end})
        else:
            assert rate is not None
            ticks, i = [], 0
            while start + round(i * 1e9 / rate) <= end:
                ticks.append(start + round(i * 1e9 / rate))
                i += 1
        for j, t in enumerate(ticks):
            nxt = ticks[j + 1] if j + 1 < len(ticks) else end
            row: dict[str, Any] = {"timestamp": t, "episode": e}
            for col, topic, field in columns:
                msgs = [(s, v) for s, v in streams[topic] if start <= s]
                if col == "reward":
                    got = [v[field] for s, v in msgs if t < s <= nxt]
                    row[col] = sum(got) if got else np.nan
                    continue
                if col == "done":
                    row[col] = any(bool(v[field]) for s, v in msgs if t < s <= nxt)
                    continue
                before = [(s, v) for s, v in msgs if s <= t]
                if not before:
                    row[col] = np.nan
                    continue
                s, v = max(before, key=lambda sv: sv[0])  # max keeps the first of equal stamps
                same = [v2 for s2, v2 in before if s2 == s]
                v = same[-1]  # the latest arrival among equal stamps
                row[col] = v[field] if t - s <= max_age_ns else np.nan
            rows.append(row)
    return pd.DataFrame(rows)


def _streams(rec: _synth.Recording, stamp: str = "header") -> dict[str, Any]:
    out = {}
    for topic, m, names in (
        (_synth.CMD_TOPIC, rec.cmd, ("v", "w")),
        (_synth.OBS_TOPIC, rec.obs, ("x", "y")),
    ):
        times = m.stamp if stamp == "header" else m.log_time
        order = np.argsort(m.log_time, kind="stable")  # arrival order
        out[topic] = [
            (int(times[i]), {names[0]: float(m.a[i]), names[1]: float(m.b[i])}) for i in order
        ]
    return out


COLUMNS = [
    ("u.v", _synth.CMD_TOPIC, "v"),
    ("u.w", _synth.CMD_TOPIC, "w"),
    ("y.robot.x", _synth.OBS_TOPIC, "x"),
    ("y.robot.y", _synth.OBS_TOPIC, "y"),
]


@pytest.fixture(scope="module")
def rec() -> _synth.Recording:
    return _synth.simulate(seconds=12.0, seed=3, drop=0.05, drop_on_ticks=True, jitter_ms=8.0)


@pytest.mark.parametrize("kind", ["mcap", "db3", "bare-mcap", "ros1", "json"])
def test_every_format_equals_the_reference_loop(
    kind: str, rec: _synth.Recording, tmp_path: Path
) -> None:
    path, pairs = _write(kind, rec, tmp_path)
    got = _read(path, Mapping.parse(pairs, rate=10))
    want = reference(_streams(rec), COLUMNS, rate=10, max_age_ns=150_000_000, gap_ns=10**9)
    assert list(got.columns) == ["timestamp", "episode", "u.v", "u.w", "y.robot.x", "y.robot.y"]
    pd.testing.assert_frame_equal(got, want, check_dtype=False)
    assert got["episode"].nunique() == 2
    # A max age shorter than the observation period: dropped messages leave NaN.
    got = _read(path, Mapping.parse(pairs, rate=10, max_age=0.02))
    want = reference(_streams(rec), COLUMNS, rate=10, max_age_ns=20_000_000, gap_ns=10**9)
    pd.testing.assert_frame_equal(got, want, check_dtype=False)
    assert got["y.robot.x"].isna().sum() > 5


@pytest.mark.parametrize("batch", [7, 61, 500])
def test_batch_size_changes_nothing(batch: int, rec: _synth.Recording, tmp_path: Path) -> None:
    path, pairs = _write("mcap", rec, tmp_path)
    for m in (
        Mapping.parse(pairs, rate=10),
        Mapping.parse(pairs, clock=_synth.OBS_TOPIC),
        Mapping.parse(pairs, rate=7.3, stamp="log", max_age=0.05),
    ):
        pd.testing.assert_frame_equal(_read(path, m, batch), _read(path, m))


def test_clock_grid_and_log_stamps(rec: _synth.Recording, tmp_path: Path) -> None:
    path, pairs = _write("mcap", rec, tmp_path)
    got = _read(path, Mapping.parse(pairs, clock=_synth.OBS_TOPIC))
    period = np.median(np.diff(np.unique(rec.obs.stamp[:1001])))
    want = reference(
        _streams(rec), COLUMNS, clock=_synth.OBS_TOPIC,
        max_age_ns=round(1.5 * period), gap_ns=10**9,
    )  # fmt: skip
    pd.testing.assert_frame_equal(got, want, check_dtype=False)
    np.testing.assert_array_equal(got["timestamp"], np.sort(rec.obs.stamp))
    # The grid's jitter figures (a histogram, constant memory) against the exact ones.
    with ForeignReader(path, Mapping.parse(pairs, clock=_synth.OBS_TOPIC)) as r:
        r.read()
        jitter = r.stats.clock_jitter()
    assert jitter is not None
    med, p99, dropped = jitter
    exact = timing_of(got["timestamp"].to_numpy(), got["episode"].to_numpy())
    assert exact.jitter_median_s is not None and exact.jitter_p99_s is not None
    assert dropped == exact.dropped > 0
    width = r.stats.period_ns / 20000
    assert abs(med - exact.jitter_median_s * 1e9) <= width
    assert abs(p99 - exact.jitter_p99_s * 1e9) <= exact.jitter_p99_s * 1e9 * 0.02 + width
    got = _read(path, Mapping.parse(pairs, rate=10, stamp="log"))
    want = reference(_streams(rec, "log"), COLUMNS, rate=10, max_age_ns=150_000_000, gap_ns=10**9)
    pd.testing.assert_frame_equal(got, want, check_dtype=False)
    assert got["timestamp"].iloc[0] == min(rec.cmd.log_time.min(), rec.obs.log_time.min())


def test_identification_from_the_bag_equals_the_grid_samples(tmp_path: Path) -> None:
    rec = _synth.simulate(seconds=60.0, seed=5, drop=0.04, drop_on_ticks=False)
    direct = pd.DataFrame(
        {
            "timestamp": rec.grid_time,
            "episode": rec.grid_episode,
            "u.v": rec.grid_u[:, 0],
            "u.w": rec.grid_u[:, 1],
            "y.robot.x": rec.grid_y[:, 0],
            "y.robot.y": rec.grid_y[:, 1],
        }
    )
    true_poles = np.linalg.eigvals(
        np.linalg.matrix_power(np.eye(2) + _synth.ACONT / _synth.BASE_HZ, 15)
    )
    ref = identify_log(Log(direct))["robot"]
    assert isinstance(ref, Identification)
    for kind in ("mcap", "ros1"):
        path, pairs = _write(kind, rec, tmp_path)
        table = _read(path, Mapping.parse(pairs, rate=10))
        pd.testing.assert_frame_equal(table, direct, check_dtype=False, rtol=0, atol=1e-9)
        got = identify_log(Log(table))["robot"]
        assert isinstance(got, Identification)
        assert got.n == ref.n == _synth.TRUE_ORDER
        for name in ("A", "B", "C", "D", "noise_covariance", "canonical_correlations"):
            np.testing.assert_allclose(getattr(got, name), getattr(ref, name), rtol=0, atol=1e-9)
    poles = np.sort_complex(np.linalg.eigvals(ref.A))
    np.testing.assert_allclose(poles, np.sort_complex(true_poles), atol=0.01)


def _json_mcap(path: Path, topics: dict[str, list[tuple[int, dict[str, Any]]]]) -> Path:
    from mcap.writer import Writer

    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="", library="test")
        ids = {}
        for topic in topics:
            ids[topic] = w.register_channel(topic, "json", 0)
        msgs = sorted((t, topic, i) for topic, ms in topics.items() for i, (t, _) in enumerate(ms))
        for t, topic, i in msgs:
            data = json.dumps(topics[topic][i][1]).encode()
            w.add_message(ids[topic], log_time=t, publish_time=t, data=data)
        w.finish()
    return path


MS = 1_000_000


def test_reward_done_and_episode_field(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    cmd = [(i * 20 * MS, {"v": float(rng.normal())}) for i in range(200)]
    reward = [(i * 7 * MS + 3 * MS, {"r": float(rng.normal()), "end": bool(i % 50 == 49)})
              for i in range(570)]  # fmt: skip
    episode = [(i * 100 * MS, {"id": i // 20}) for i in range(40)]
    path = _json_mcap(tmp_path / "rl.mcap", {"/cmd": cmd, "/reward": reward, "/episode": episode})
    pairs = ["u.v=/cmd:v", "reward=/reward:r", "done=/reward:end"]
    m = Mapping.parse([*pairs, "episode=/episode:id", "truncated=/reward:end"], rate=50)
    got = _read(path, m)
    small = _read(path, m, batch=5)
    pd.testing.assert_frame_equal(got, small)
    assert list(got.columns) == ["timestamp", "episode", "u.v", "reward", "done", "truncated"]
    assert got["truncated"].tolist() == got["done"].tolist()
    got = got.drop(columns="truncated")
    assert got["episode"].tolist() == sorted(got["episode"].tolist())
    starts = got.groupby("episode")["timestamp"].min().tolist()
    assert starts == [0, 2000 * MS]  # the episode field changed from 0 to 1 at 2.0 s
    streams = {
        "/cmd": cmd, "/reward": [(t, {"r": v["r"], "end": v["end"]}) for t, v in reward],
    }  # fmt: skip
    cols = [("u.v", "/cmd", "v"), ("reward", "/reward", "r"), ("done", "/reward", "end")]
    for key, part in got.groupby("episode"):
        e = int(str(key))
        lo = part["timestamp"].min()
        hi = starts[e + 1] if e + 1 < len(starts) else 10**18
        sub = {k: [(t, v) for t, v in s if lo <= t < hi] for k, s in streams.items()}
        want = reference(sub, cols, rate=50, max_age_ns=30 * MS, gap_ns=10**12)
        want["episode"] = e
        pd.testing.assert_frame_equal(part.reset_index(drop=True), want, check_dtype=False)
    total = sum(v["r"] for t, v in reward if t > 0)
    assert got["reward"].sum() == pytest.approx(total, abs=1e-9)


def test_metadata_says_where_columns_came_from(rec: _synth.Recording, tmp_path: Path) -> None:
    path, pairs = _write("mcap", rec, tmp_path)
    with ForeignReader(path, Mapping.parse(pairs, rate=10)) as r:
        meta = r.read().schema.metadata
    doc = json.loads(meta[MAPPING_KEY.encode()])
    assert meta[b"cvatool.contract"] == b"1"
    assert doc["grid"] == {"period_s": 0.1, "rate_hz": 10.0}
    assert doc["max_age_s"] == pytest.approx(0.15) and doc["gap_s"] == 1.0
    assert doc["columns"]["y.robot.x"] == {
        "topic": "/tracker/point",
        "field": "point.x",
        "type": "geometry_msgs/msg/PointStamped",
        "stamp": "header.stamp",
    }


@pytest.mark.parametrize(
    ("pair", "needle"),
    [
        ("u.v=/cmd_vell:twist.linear.x", "no topic /cmd_vell; did you mean /cmd_vel?"),
        ("u.v=/cmd_vel:twist.linear.q", "numeric fields: header.stamp.sec,"),
        ("u.v=/cmd_vel:header.frame_id", "is a string, not a number"),
        ("u.v=/cmd_vel:twist", "is a message (geometry_msgs/msg/Twist), not a number"),
    ],
)
def test_mapping_errors_name_the_fix(
    pair: str, needle: str, rec: _synth.Recording, tmp_path: Path
) -> None:
    path, _ = _write("mcap", rec, tmp_path)
    with pytest.raises(LogError) as err:
        ForeignReader(path, Mapping.parse([pair, "y.a.x=/tracker/point:point.x"], rate=10))
    assert needle in str(err.value)
    assert str(err.value).startswith(str(path))


@pytest.mark.parametrize(
    "pair",
    ["v=/cmd:x", "u.v.x=/cmd:x", "y.ball=/b:x", "u.v=/cmd", "u.v/cmd:x", "u.v=/cmd:a..b",
     "u.v=/cmd:a[x]", "timestamp=/cmd:x"],
)  # fmt: skip
def test_bad_pairs_are_refused_by_the_mapping(pair: str) -> None:
    with pytest.raises(MappingError):
        Mapping.parse([pair], rate=10)


def test_mapping_options_are_validated(tmp_path: Path) -> None:
    pairs = ["u.v=/cmd:x"]
    for bad in ({"rate": 0}, {"rate": float("nan")}, {"max_age": -1}, {"gap": 0}):
        with pytest.raises(MappingError):
            Mapping.parse(pairs, **bad)  # type: ignore[arg-type]
    with pytest.raises(MappingError, match="not both"):
        Mapping.parse(pairs, rate=10, clock="/cmd")
    with pytest.raises(MappingError, match="twice"):
        Mapping.parse([*pairs, *pairs])
    f = tmp_path / "m.toml"
    f.write_text('rate = 20\nmax_age = 0.2\n[map]\n"u.v" = "/cmd:x"\n"y.b.x" = "/b:p.x"\n')
    m = Mapping.from_toml(f)
    assert m.rate == 20 and m.max_age == 0.2 and m.topics == ("/cmd", "/b")
    m2 = m.merged(["u.v=/other:y"], clock="/b")
    moved = m2.column("u.v")
    assert m2.rate is None and m2.clock == "/b" and moved is not None and moved.topic == "/other"
    f.write_text('rate = 20\nspeed = 3\n[map]\n"u.v" = "/cmd:x"\n')
    with pytest.raises(MappingError, match=r"m\.toml: unknown key 'speed'"):
        Mapping.from_toml(f)
    f.write_text("rate = [")
    with pytest.raises(MappingError, match="not valid TOML"):
        Mapping.from_toml(f)


def test_a_topic_that_falls_silent_does_not_hold_the_stream(tmp_path: Path) -> None:
    """Observations stop for 4 s while commands go on: rows keep coming, equal to the loop."""
    rec = _synth.simulate(seconds=12.0, episodes=1, seed=8, jitter_ms=3.0)
    keep = (rec.obs.stamp < _synth.T0_NS + 4 * 10**9) | (rec.obs.stamp > _synth.T0_NS + 8 * 10**9)
    obs = _synth.Messages(*(getattr(rec.obs, f)[keep] for f in ("stamp", "log_time", "a", "b")))
    rec = _synth.Recording(rec.cmd, obs, rec.grid_time, rec.grid_episode, rec.grid_u, rec.grid_y)
    path = _synth.write_rosbag2(rec, tmp_path / "silent")
    m = Mapping.parse(_synth.MAPPING, rate=10)
    want = reference(_streams(rec), COLUMNS, rate=10, max_age_ns=150_000_000, gap_ns=10**9)
    for batch in (5, 64, 65536):
        got = _read(path, m, batch)
        pd.testing.assert_frame_equal(got, want, check_dtype=False)
    assert got["y.robot.x"].isna().sum() == 39  # 4 s of ticks, less the 150 ms still fresh
    with ForeignReader(path, m) as r:
        list(r.batches(64))
        assert r.stats.late == {}
        assert any("y.robot.x: 39 of 120 ticks" in w for w in r.warnings())


def test_messages_stamped_before_written_ticks_are_counted_late(tmp_path: Path) -> None:
    cmd = [(i * 20 * MS, {"v": float(i)}) for i in range(300)]
    # The observations' header stamps trail their log times by 2.5 s: later than the grid.
    obs = [(i * 20 * MS + 2500 * MS, {"header": {"stamp": {"sec": 0, "nanosec": i * 20 * MS}},
            "x": float(i)}) for i in range(200)]  # fmt: skip
    path = _json_mcap(tmp_path / "late.mcap", {"/cmd": cmd, "/obs": obs})
    with ForeignReader(path, Mapping.parse(["u.v=/cmd:v", "y.a.x=/obs:x"], rate=50)) as r:
        list(r.batches(16))
        assert r.stats.late.get("/obs", 0) > 0
        assert any("/obs:" in w and "arrived after their ticks" in w for w in r.warnings())

"""Synthetic robot logs from a known linear system, for the tests and the benchmark.

The plant is a continuous-time linear system (``ACONT``, ``BCONT``, ``CMAT``)
stepped at 150 Hz (Euler) with its command held constant over 100 ms, so on
a 10 Hz grid it is exactly a discrete LTI system of order 2 with 2 inputs
and 2 outputs.  It is recorded as a robot would:

* commands ``/cmd_vel`` (``geometry_msgs/TwistStamped``: ``twist.linear.x``,
  ``twist.angular.z``) re-published at 50 Hz;
* observations ``/tracker/point`` (``geometry_msgs/PointStamped``:
  ``point.x``, ``point.y``) at 30 Hz, with measurement noise;
* ``header.stamp`` = the sample time; log time = stamp + a fixed delay per
  topic + jitter (uniform in ``[0, jitter)``);
* some messages dropped (never the first of an episode, and, unless
  ``drop_on_ticks``, none stamped on a 10 Hz tick);
* episodes separated by a silent gap.

:func:`simulate` gives the messages as arrays and the samples on the 10 Hz
grid; the ``write_*`` functions put the messages in a ROS 2 MCAP, a rosbag2
``.db3``, a ROS 1 bag or a JSON MCAP.  :func:`raw_cdr` builds serialized
messages with numpy, for bags of millions of messages.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

ACONT = np.array([[-1.0, 3.0], [-3.0, -1.0]])
BCONT = np.array([[1.0, 0.0], [0.5, 2.0]])
CMAT = 100.0 * np.array([[1.0, 0.0], [0.3, 1.0]])  # outputs in pixels, as a camera sees
BASE_HZ = 150
GRID_HZ = 10
CMD_HZ = 50
OBS_HZ = 30
T0_NS = 1_700_000_000_000_000_000
FRAME = b"base_link"
CMD_TOPIC = "/cmd_vel"
OBS_TOPIC = "/tracker/point"
CMD_TYPE = "geometry_msgs/msg/TwistStamped"
OBS_TYPE = "geometry_msgs/msg/PointStamped"
MAPPING = [
    f"u.v={CMD_TOPIC}:twist.linear.x",
    f"u.w={CMD_TOPIC}:twist.angular.z",
    f"y.robot.x={OBS_TOPIC}:point.x",
    f"y.robot.y={OBS_TOPIC}:point.y",
]
TRUE_ORDER = 2


@dataclass(frozen=True)
class Messages:
    """One topic's messages: header stamps and log times (ns) and two values each."""

    stamp: np.ndarray
    log_time: np.ndarray
    a: np.ndarray
    b: np.ndarray


@dataclass(frozen=True)
class Recording:
    """A simulated recording: the messages, and the plant's samples on the 10 Hz grid."""

    cmd: Messages
    obs: Messages
    grid_time: np.ndarray  # ns, every 100 ms of every episode
    grid_episode: np.ndarray
    grid_u: np.ndarray  # (n, 2)
    grid_y: np.ndarray  # (n, 2): y at the tick (noise included), as the sensor saw it


def simulate(
    seconds: float = 60.0,
    episodes: int = 2,
    *,
    seed: int = 0,
    delay_ms: tuple[float, float] = (4.0, 11.0),
    jitter_ms: float = 2.0,
    drop: float = 0.03,
    drop_on_ticks: bool = False,
    gap_s: float = 5.0,
    noise: float = 2.0,
) -> Recording:
    """Simulate the plant and its recording (see the module docstring).

    Parameters
    ----------
    seconds : float
        Length of each episode.
    episodes : int
        Episodes, separated by ``gap_s`` seconds without messages.
    seed : int
        The one source of randomness.
    delay_ms, jitter_ms : float
        Log time minus stamp: the fixed delay of ``/cmd_vel`` and of the
        observations, plus uniform jitter in ``[0, jitter_ms)``.
    drop : float
        Share of messages dropped.
    drop_on_ticks : bool
        Whether messages stamped on a 10 Hz tick may be dropped too.
    gap_s : float
        Silence between episodes.
    noise : float
        Standard deviation of the measurement noise, in pixels.
    """
    rng = np.random.default_rng(seed)
    steps = round(seconds * GRID_HZ)
    sub = BASE_HZ // GRID_HZ
    a_base = np.eye(2) + ACONT / BASE_HZ
    b_base = BCONT / BASE_HZ
    cmd_t, cmd_v, obs_t, obs_v, grid_t, grid_e, grid_u, grid_y = ([] for _ in range(8))
    start = T0_NS
    for ep in range(episodes):
        u = rng.choice([-1.0, 0.0, 1.0], size=(steps, 2))
        x = rng.normal(size=2)
        n_base = steps * sub
        xs = np.empty((n_base, 2))
        for n in range(n_base):
            xs[n] = x
            x = a_base @ x + b_base @ u[n // sub]
        ys = xs @ CMAT.T + noise * rng.normal(size=(n_base, 2))
        base_ns = start + np.rint(np.arange(n_base) * (1e9 / BASE_HZ)).astype(np.int64)
        cmd_i = np.arange(0, n_base, BASE_HZ // CMD_HZ)
        obs_i = np.arange(0, n_base, BASE_HZ // OBS_HZ)
        cmd_t.append(base_ns[cmd_i])
        cmd_v.append(u[cmd_i // sub])
        obs_t.append(base_ns[obs_i])
        obs_v.append(ys[obs_i])
        tick_i = np.arange(0, n_base, sub)
        grid_t.append(base_ns[tick_i])
        grid_e.append(np.full(len(tick_i), ep, np.int64))
        grid_u.append(u)
        grid_y.append(ys[tick_i])
        start = int(base_ns[-1]) + round(gap_s * 1e9)
    grid_time = np.concatenate(grid_t)
    ticks = set(grid_time.tolist())
    episode_starts = {int(t[0]) for t in cmd_t} | {int(t[0]) for t in obs_t}

    def record(times: list[np.ndarray], values: list[np.ndarray], delay: float) -> Messages:
        t = np.concatenate(times)
        v = np.concatenate(values)
        keep = rng.random(len(t)) >= drop
        keep |= np.isin(t, list(episode_starts))
        if not drop_on_ticks:
            keep |= np.isin(t, list(ticks))
        t, v = t[keep], v[keep]
        lag = np.rint((delay + jitter_ms * rng.random(len(t))) * 1e6).astype(np.int64)
        return Messages(t, t + lag, v[:, 0].copy(), v[:, 1].copy())

    return Recording(
        record(cmd_t, cmd_v, delay_ms[0]),
        record(obs_t, obs_v, delay_ms[1]),
        grid_time,
        np.concatenate(grid_e),
        np.concatenate(grid_u),
        np.concatenate(grid_y),
    )


def _ordered(rec: Recording) -> list[tuple[int, int, int]]:
    """(log time, topic 0/1, index) of every message, in log-time order."""
    rows = [(int(t), 0, i) for i, t in enumerate(rec.cmd.log_time)]
    rows += [(int(t), 1, i) for i, t in enumerate(rec.obs.log_time)]
    rows.sort()
    return rows


def raw_cdr(kind: str, stamp: np.ndarray, a: np.ndarray, b: np.ndarray) -> list[bytes]:
    """Serialized CDR messages (``twist`` or ``point``), built with numpy (frame ``base_link``)."""
    n = len(stamp)
    count = 6 if kind == "twist" else 3
    dt = np.dtype(
        [("enc", "<u4"), ("sec", "<i4"), ("nsec", "<u4"), ("slen", "<u4"), ("frame", "S10"),
         ("pad", "V2"), ("v", "<f8", (count,))]
    )  # fmt: skip
    arr = np.zeros(n, dt)
    arr["enc"] = 0x100  # bytes 00 01 00 00: little-endian CDR
    arr["sec"] = stamp // 1_000_000_000
    arr["nsec"] = stamp % 1_000_000_000
    arr["slen"] = len(FRAME) + 1
    arr["frame"] = FRAME
    arr["v"][:, 0] = a
    arr["v"][:, 5 if kind == "twist" else 1] = b
    data = arr.tobytes()
    size = dt.itemsize
    return [data[i * size : (i + 1) * size] for i in range(n)]


def write_rosbag2(rec: Recording, path: str | Path, storage: str = "mcap") -> Path:
    """Write a rosbag2 folder (``mcap`` or ``sqlite3`` storage); return the folder."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    raws = (raw_cdr("twist", rec.cmd.stamp, rec.cmd.a, rec.cmd.b),
            raw_cdr("point", rec.obs.stamp, rec.obs.a, rec.obs.b))  # fmt: skip
    with Writer(Path(path), version=9, storage_plugin=plugin) as w:
        conns = (w.add_connection(CMD_TOPIC, CMD_TYPE, typestore=ts),
                 w.add_connection(OBS_TOPIC, OBS_TYPE, typestore=ts))  # fmt: skip
        for log_time, topic, i in _ordered(rec):
            w.write(conns[topic], log_time, raws[topic][i])
    return Path(path)


def write_rosbag1(rec: Recording, path: str | Path) -> Path:
    """Write a ROS 1 bag (messages serialized by rosbags)."""
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC)
    time_t = ts.types["builtin_interfaces/msg/Time"]
    header_t = ts.types["std_msgs/msg/Header"]
    vec_t = ts.types["geometry_msgs/msg/Vector3"]

    def header(ns: int, seq: int) -> Any:
        return header_t(seq, time_t(ns // 1_000_000_000, ns % 1_000_000_000), FRAME.decode())

    def cmd(i: int) -> bytes:
        m = rec.cmd
        twist = ts.types["geometry_msgs/msg/Twist"](
            vec_t(float(m.a[i]), 0.0, 0.0), vec_t(0.0, 0.0, float(m.b[i]))
        )
        msg = ts.types[CMD_TYPE](header(int(m.stamp[i]), i), twist)
        return bytes(ts.serialize_ros1(msg, CMD_TYPE))

    def obs(i: int) -> bytes:
        m = rec.obs
        point = ts.types["geometry_msgs/msg/Point"](float(m.a[i]), float(m.b[i]), 0.0)
        msg = ts.types[OBS_TYPE](header(int(m.stamp[i]), i), point)
        return bytes(ts.serialize_ros1(msg, OBS_TYPE))

    with Writer(Path(path)) as w:
        conns = (w.add_connection(CMD_TOPIC, CMD_TYPE, typestore=ts),
                 w.add_connection(OBS_TOPIC, OBS_TYPE, typestore=ts))  # fmt: skip
        for log_time, topic, i in _ordered(rec):
            w.write(conns[topic], log_time, cmd(i) if topic == 0 else obs(i))
    return Path(path)


def write_json_mcap(rec: Recording, path: str | Path) -> Path:
    """Write the messages as a Foxglove-style JSON MCAP (``timestamp`` {sec, nsec})."""
    from mcap.writer import Writer

    schemas = {
        CMD_TOPIC: {"type": "object", "properties": {
            "timestamp": {"type": "object", "properties": {"sec": {"type": "integer"},
                                                           "nsec": {"type": "integer"}}},
            "linear": {"type": "object", "properties": {"x": {"type": "number"}}},
            "angular": {"type": "object", "properties": {"z": {"type": "number"}}}}},
        OBS_TOPIC: {"type": "object", "properties": {
            "timestamp": {"type": "object", "properties": {"sec": {"type": "integer"},
                                                           "nsec": {"type": "integer"}}},
            "x": {"type": "number"}, "y": {"type": "number"}}},
    }  # fmt: skip
    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="", library="cvatool tests")
        ids = []
        for name, schema in schemas.items():
            sid = w.register_schema(name.strip("/"), "jsonschema", json.dumps(schema).encode())
            ids.append(w.register_channel(name, "json", sid))
        for log_time, topic, i in _ordered(rec):
            m = rec.cmd if topic == 0 else rec.obs
            stamp = {
                "sec": int(m.stamp[i]) // 1_000_000_000,
                "nsec": int(m.stamp[i]) % 1_000_000_000,
            }
            doc: dict[str, object] = {"timestamp": stamp}
            if topic == 0:
                doc |= {"linear": {"x": float(m.a[i])}, "angular": {"z": float(m.b[i])}}
            else:
                doc |= {"x": float(m.a[i]), "y": float(m.b[i])}
            w.add_message(
                ids[topic], log_time=log_time, publish_time=log_time, data=json.dumps(doc).encode()
            )
        w.finish()
    return Path(path)

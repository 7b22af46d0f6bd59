"""The vectorised field extractor against rosbags' own deserializer, over standard ROS types.

Random messages of many types are serialized by rosbags (CDR and ROS 1);
every numeric leaf the extractor plans must equal what rosbags decodes.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from rosbags.interfaces import Nodetype
from rosbags.typesys import Stores, get_typestore

from cvatool.io.foreign._cdr import Plan, _MessageDecodeError, _Unplannable, deserialize_fields
from cvatool.io.foreign._rostypes import NUMERIC, fields_of, numeric_fields, resolve
from cvatool.io.mapping import parse_field

ROS2 = get_typestore(Stores.ROS2_HUMBLE)
ROS1 = get_typestore(Stores.ROS1_NOETIC)

TYPES = [
    "geometry_msgs/msg/TwistStamped",
    "geometry_msgs/msg/PoseWithCovarianceStamped",
    "geometry_msgs/msg/PointStamped",
    "sensor_msgs/msg/JointState",
    "sensor_msgs/msg/Imu",
    "sensor_msgs/msg/NavSatFix",
    "sensor_msgs/msg/Range",
    "sensor_msgs/msg/BatteryState",
    "nav_msgs/msg/Odometry",
    "std_msgs/msg/Float32MultiArray",
    "std_msgs/msg/Bool",
    "std_msgs/msg/Int8",
    "geometry_msgs/msg/Polygon",
    "sensor_msgs/msg/Joy",
]

# These put a sequence of messages before their numbers: rosbags decodes them.
SEQUENCE_OF_MESSAGES = ("std_msgs/msg/Float32MultiArray", "geometry_msgs/msg/Polygon")

_FLOAT: dict[str, type[np.floating[Any]]] = {"float32": np.float32, "float64": np.float64}


def _value(ts: Any, desc: tuple[Any, Any], rng: np.random.Generator) -> Any:
    kind, detail = desc
    if kind == Nodetype.BASE:
        prim = detail[0]
        if prim == "string":
            return "x" * int(rng.integers(0, 7))
        if prim == "bool":
            return bool(rng.integers(0, 2))
        if prim in _FLOAT:
            return float(_FLOAT[prim](rng.normal() * 100))  # rounded to the type
        info = np.iinfo(NUMERIC[prim])
        return int(rng.integers(info.min, info.max, endpoint=True))
    if kind == Nodetype.NAME:
        return _message(ts, detail, rng)
    sub, length = detail
    n = length if kind == Nodetype.ARRAY else int(rng.integers(0, 4))
    if sub[0] == Nodetype.BASE and sub[1][0] in NUMERIC:
        prim = sub[1][0]
        items = [_value(ts, sub, rng) for _ in range(n)]
        return np.array(items, dtype=np.dtype(NUMERIC[prim]))
    return [_value(ts, sub, rng) for _ in range(n)]


def _message(ts: Any, msgtype: str, rng: np.random.Generator) -> Any:
    cls = ts.types[msgtype]
    return cls(**{name: _value(ts, desc, rng) for name, desc in fields_of(ts, msgtype)})


def _paths(ts: Any, msgtype: str) -> list[tuple[str | int, ...]]:
    out = []
    for text, _ in numeric_fields(ts, msgtype):
        for concrete in (text.replace("[i]", "[0]"), text.replace("[i]", "[2]")):
            concrete = concrete.split("[0..")[0] + "[0]" if "[0.." in concrete else concrete
            out.append(parse_field(concrete))
    return list(dict.fromkeys(out))


@pytest.mark.parametrize("ros1", [False, True], ids=["cdr", "ros1"])
@pytest.mark.parametrize("msgtype", TYPES)
def test_plan_equals_rosbags(msgtype: str, ros1: bool) -> None:
    ts = ROS1 if ros1 else ROS2
    if msgtype not in ts.fielddefs:
        pytest.skip(f"{msgtype} not in the store")
    rng = np.random.default_rng(abs(hash((msgtype, ros1))) % 2**32)
    msgs = [_message(ts, msgtype, rng) for _ in range(40)]
    ser = ts.serialize_ros1 if ros1 else ts.serialize_cdr
    raws = [bytes(ser(m, msgtype)) for m in msgs]
    paths = _paths(ts, msgtype)
    assert paths, "every listed type has numeric fields"
    for p in paths:
        resolve(ts, msgtype, p)
    want = deserialize_fields(ts, msgtype, raws, paths, ros1)
    planned = 0
    for p in paths:  # one path at a time: each plan stops at its own field
        try:
            plan = Plan(ts, msgtype, [p], ros1)
        except _Unplannable:
            continue
        got = plan.run(raws)[p].astype(np.float64)
        np.testing.assert_array_equal(got, want[p], err_msg=str(p))
        planned += 1
    try:
        together = Plan(ts, msgtype, paths, ros1).run(raws)
    except _Unplannable:
        together = {}
    for p, v in together.items():
        np.testing.assert_array_equal(v.astype(np.float64), want[p], err_msg=str(p))
    assert planned or msgtype in SEQUENCE_OF_MESSAGES


def test_header_stamp_exact_and_short_message() -> None:
    ts = ROS2
    t = "geometry_msgs/msg/TwistStamped"
    rng = np.random.default_rng(1)
    msg = _message(ts, t, rng)
    raw = bytes(ts.serialize_cdr(msg, t))
    sec, nsec = ("header", "stamp", "sec"), ("header", "stamp", "nanosec")
    plan = Plan(ts, t, [sec, nsec, ("twist", "angular", "z")], ros1=False)
    got = plan.run([raw, raw])
    assert int(got[sec][1]) == msg.header.stamp.sec
    assert int(got[nsec][0]) == msg.header.stamp.nanosec
    with pytest.raises(_MessageDecodeError) as err:
        plan.run([raw, raw[:-3]])
    assert err.value.index == 1
    with pytest.raises(_MessageDecodeError):
        plan.run([b"\x00\x00\x00\x00" + raw[4:]])  # big-endian header: not this path

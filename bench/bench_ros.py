"""ROS 2 bag ingest benchmark (issue 11, item 6): speed against rosbags, and streamed memory.

1. Speed.  A ROS 2 MCAP bag of 10^6 messages on two topics
   (``geometry_msgs/TwistStamped`` at 50 Hz, ``geometry_msgs/PointStamped`` at
   30 Hz), four mapped fields.  In the same run, each as a whole process
   (interpreter start-up and imports included):

   * the baseline: rosbags' own ``AnyReader`` loop that deserialises every
     message (``reader.deserialize(raw, conn.msgtype)``) and reads the four
     fields;
   * ``cvatool convert BAG out.parquet --map ... --rate 10``: ingest, decode,
     align, write the Parquet log;
   * ``cvatool inspect --json BAG --map ...``: ingest, decode, align, summarise.

   The issue asks for cvatool within 2x of the baseline.  The in-process time
   of the baseline loop alone is printed beside it.

2. Memory.  ``cvatool convert`` of a 10^7-message bag of the same kind, run
   alone in a child process: its peak RSS against the in-memory size of the
   output columns (rows x 6 columns x 8 bytes), on a 30 Hz clock grid (one
   tick per observation).  The issue asks for a ratio under 2.  The peak RSS
   of the same command on a 10^3-message bag is printed as the fixed part.

It prints figures and never asserts.  ``python -m bench.bench_ros --messages N
--memory-messages M`` runs other sizes (0 skips a part).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from cvatool.io.foreign._synth import CMD_TYPE, OBS_TYPE, raw_cdr

CMD, OBS = "/cmd_vel", "/tracker/point"
MAPS = [
    f"u.v={CMD}:twist.linear.x",
    f"u.w={CMD}:twist.angular.z",
    f"y.robot.x={OBS}:point.x",
    f"y.robot.y={OBS}:point.y",
]
BLOCK_SECONDS = 10_000.0  # 8e5 messages per block
T0 = 1_700_000_000_000_000_000


def write_bag(folder: Path, messages: int, seed: int = 0) -> tuple[Path, int]:
    """A rosbag2 MCAP bag with ``messages`` messages (5/8 commands, 3/8 observations).

    Returns the ``.mcap`` file and the number of observations.  Stamps are
    exact; log time = stamp + 4 ms (commands) or 11 ms (observations) + up to
    2 ms of jitter.  Written block by block, so memory stays bounded here too.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    rng = np.random.default_rng(seed)
    ts = get_typestore(Stores.ROS2_HUMBLE)
    seconds = messages / 80.0
    n_obs = 0
    written = 0
    with Writer(folder, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = (w.add_connection(CMD, CMD_TYPE, typestore=ts),
                 w.add_connection(OBS, OBS_TYPE, typestore=ts))  # fmt: skip
        start = 0.0
        while start < seconds and written < messages:
            stop = min(start + BLOCK_SECONDS, seconds)
            i_cmd = np.arange(np.ceil(start * 50), np.ceil(stop * 50), dtype=np.int64)
            i_obs = np.arange(np.ceil(start * 30), np.ceil(stop * 30), dtype=np.int64)
            t_cmd = T0 + i_cmd * 20_000_000
            t_obs = T0 + np.rint(i_obs * (1e9 / 30)).astype(np.int64)
            raws = raw_cdr("twist", t_cmd, rng.normal(size=len(t_cmd)), rng.normal(size=len(t_cmd)))
            raws += raw_cdr(
                "point", t_obs, rng.normal(size=len(t_obs)), rng.normal(size=len(t_obs))
            )
            lag = np.r_[np.full(len(t_cmd), 4_000_000), np.full(len(t_obs), 11_000_000)]
            log = np.r_[t_cmd, t_obs] + lag + rng.integers(0, 2_000_000, len(lag))
            topic = np.r_[np.zeros(len(t_cmd), np.int64), np.ones(len(t_obs), np.int64)]
            order = np.argsort(log, kind="stable")[: messages - written]
            for k in order.tolist():
                w.write(conns[topic[k]], int(log[k]), raws[k])
            n_obs += int(np.count_nonzero(topic[order]))
            written += len(order)
            start = stop
    return folder / f"{folder.name}.mcap", n_obs


BASELINE = """
import sys, time
t0 = time.process_time()
from pathlib import Path
from rosbags.highlevel import AnyReader
total = 0.0
with AnyReader([Path(sys.argv[1])]) as reader:
    for conn, t, raw in reader.messages():
        msg = reader.deserialize(raw, conn.msgtype)
        if conn.topic == "/cmd_vel":
            total += msg.twist.linear.x + msg.twist.angular.z
        else:
            total += msg.point.x + msg.point.y
print(time.process_time() - t0, total)
"""


def child(args: list[str]) -> tuple[float, float, int, str]:
    """Run ``args`` alone; (wall s, CPU s, peak RSS bytes, its stdout)."""
    code = (
        "import resource, subprocess, sys\n"
        "r = subprocess.run(sys.argv[1:], capture_output=True, text=True)\n"
        "u = resource.getrusage(resource.RUSAGE_CHILDREN)\n"
        "head = f'{u.ru_utime + u.ru_stime} {u.ru_maxrss} {r.returncode}'\n"
        "sys.stdout.write(head + '\\n' + r.stdout)\n"
        "sys.stderr.write(r.stderr)\n"
    )
    start = time.perf_counter()
    out = subprocess.run(
        [sys.executable, "-c", code, *args],
        capture_output=True,
        text=True,
        check=True,
        env={**os.environ, "TTY_COMPATIBLE": "0"},
    )
    wall = time.perf_counter() - start
    head, _, rest = out.stdout.partition("\n")
    cpu, kib, rc = head.split()
    if rc != "0":
        raise RuntimeError(f"{' '.join(args)} exited {rc}: {out.stderr.strip()}")
    return wall, float(cpu), int(kib) * 1024, rest


def cvatool(*args: str) -> list[str]:
    return [sys.executable, "-m", "cvatool", *args]


def maps() -> list[str]:
    return [a for pair in MAPS for a in ("--map", pair)]


def bench_speed(folder: Path, messages: int) -> None:
    t0 = time.perf_counter()
    bag, _ = write_bag(folder / "speed", messages)
    print(f"wrote a ROS 2 MCAP bag of {messages:,} messages ({bag.stat().st_size / 1e6:.0f} MB) "
          f"in {time.perf_counter() - t0:.1f} s")  # fmt: skip
    out = folder / "speed.parquet"
    runs = {
        "rosbags AnyReader + deserialize (baseline)": [sys.executable, "-c", BASELINE, str(bag)],
        "cvatool convert --rate 10": cvatool(
            "convert", str(bag), str(out), *maps(), "--rate", "10"
        ),
        "cvatool inspect --json --rate 10": cvatool(
            "inspect", "--json", str(bag), *maps(), "--rate", "10"
        ),
    }
    base: tuple[float, float] | None = None
    for label, args in runs.items():
        wall, cpu, rss, stdout = child(args)
        if base is None:
            base = wall, cpu
            inner = float(stdout.split()[0])
            extra = f"; its loop alone {inner:.2f} s CPU in-process"
        else:
            extra = (
                f"; ratio to baseline {wall / base[0]:.2f} wall, {cpu / base[1]:.2f} CPU (limit 2)"
            )
        print(
            f"  {label}: {wall:.2f} s wall, {cpu:.2f} s CPU, peak RSS {rss / 2**20:.0f} MiB{extra}"
        )
    out.unlink(missing_ok=True)
    for p in sorted((folder / "speed").iterdir()):
        p.unlink()


def bench_memory(folder: Path, messages: int) -> None:
    t0 = time.perf_counter()
    bag, n_obs = write_bag(folder / "memory", messages, seed=1)
    print(f"wrote a ROS 2 MCAP bag of {messages:,} messages ({bag.stat().st_size / 1e9:.2f} GB) "
          f"in {time.perf_counter() - t0:.0f} s")  # fmt: skip
    small, _ = write_bag(folder / "small", 1000, seed=2)
    out = folder / "memory.parquet"
    args = ["--clock", OBS]
    _, _, fixed, _ = child(cvatool("convert", str(small), str(out), *maps(), *args))
    wall, cpu, rss, _ = child(cvatool("convert", str(bag), str(out), *maps(), *args))
    import pyarrow.parquet as pq

    rows = pq.ParquetFile(out).metadata.num_rows
    size = rows * 6 * 8
    print(f"  convert --clock {OBS}: {rows:,} rows x 6 columns = {size / 2**20:.0f} MiB "
          f"of columns; peak RSS {rss / 2**20:.0f} MiB, ratio {rss / size:.2f} (limit 2); "
          f"{wall:.0f} s wall, {cpu:.0f} s CPU; the same on 10^3 messages: "
          f"{fixed / 2**20:.0f} MiB (fixed part)")  # fmt: skip
    assert rows == n_obs


def main(argv: list[str] | None = None) -> None:
    """Run both measurements and print their figures."""
    parser = argparse.ArgumentParser(prog="python -m bench.bench_ros", description=__doc__)
    parser.add_argument("--messages", type=int, default=1_000_000, help="messages, speed part")
    parser.add_argument(
        "--memory-messages", type=int, default=10_000_000, help="messages, memory part"
    )
    args = parser.parse_args([] if argv is None else argv)
    with tempfile.TemporaryDirectory(prefix="cvatool-bench-ros-") as tmp:
        if args.messages:
            bench_speed(Path(tmp), args.messages)
        if args.memory_messages:
            bench_memory(Path(tmp), args.memory_messages)


if __name__ == "__main__":
    main(sys.argv[1:])

"""Foxglove's reader, ``@mcap/core`` (McapIndexedReader) under node, reads cvatool's MCAP files.

The test installs ``@mcap/core`` and ``@mcap/support`` (its zstd decoder)
with npm into a cache folder (pytest's cache, else a temporary folder) and
skips when node or npm is missing or the registry cannot be reached.
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
from npm_helpers import npm_folder

from cvatool import io
from cvatool.contract import Log

PACKAGES = ["@mcap/core@2", "@mcap/support@1"]

SCRIPT = r"""
const fs = require("fs/promises");
const { McapIndexedReader } = require("@mcap/core");
const { loadDecompressHandlers } = require("@mcap/support");

async function main() {
  const [path, start, end, output] = process.argv.slice(2);
  const fh = await fs.open(path, "r");
  const size = (await fh.stat()).size;
  const readable = {
    size: async () => BigInt(size),
    read: async (offset, length) => {
      const buf = Buffer.alloc(Number(length));
      await fh.read(buf, 0, Number(length), Number(offset));
      return new Uint8Array(buf.buffer, buf.byteOffset, buf.byteLength);
    },
  };
  const reader = await McapIndexedReader.Initialize({
    readable,
    decompressHandlers: await loadDecompressHandlers(),
  });
  const dump = async (args) => {
    const out = [];
    for await (const m of reader.readMessages(args)) {
      const channel = reader.channelsById.get(m.channelId);
      const schema = reader.schemasById.get(channel.schemaId);
      out.push([channel.topic, schema.name, m.logTime.toString(), Buffer.from(m.data).toString()]);
    }
    return out;
  };
  const all = await dump({ validateCrcs: true });
  const range = await dump({ startTime: BigInt(start), endTime: BigInt(end), validateCrcs: true });
  const topics = await dump({ topics: ["/obs/ball"] });
  await fs.writeFile(output, JSON.stringify({ all, range, topics }));
  await fh.close();
}
// exit as soon as the answer is written, whatever handle the reader's modules leave open
main().then(() => process.exit(0), (err) => { console.error(String(err)); process.exit(1); });
"""


@pytest.fixture(scope="module")
def node_modules(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder with @mcap/core installed (installed once, then cached)."""
    folder = npm_folder(request.config, tmp_path_factory, "npm-mcap", PACKAGES, "@mcap/core")
    (folder / "read.js").write_text(SCRIPT)
    return folder


def _node(folder: Path, path: Path, start: int, end: int) -> dict[str, list[list[str]]]:
    # the answer goes to a file, not a pipe: once (CI, 2026-12-15) node was killed at the
    # timeout, part of its answer read from stdout, where it takes 0.6 s
    answer = path.with_name(path.name + ".node.json")
    done = subprocess.run(
        ["node", str(folder / "read.js"), str(path), str(start), str(end), str(answer)],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "NODE_PATH": str(folder / "node_modules")},
        cwd=folder,
    )
    assert done.returncode == 0, done.stderr
    out: dict[str, list[list[str]]] = json.loads(answer.read_text())
    return out


def test_foxglove_reads_every_message_and_time_ranges(
    tmp_path: Path, make_log, node_modules: Path
) -> None:
    log = make_log(rows=800, episodes=3)  # timestamps restart in each episode
    t = log.table.copy()
    t["truth.ball.x"] = np.linspace(0, 1, len(t))
    log = Log(table=t, metadata=log.metadata)
    scene = io.ExtraChannel(
        "/scene",
        "foxglove.SceneUpdate",
        b'{"type": "object"}',
        [json.dumps({"step": i}).encode() if i % 4 == 0 else None for i in range(len(t))],
    )
    path = tmp_path / "x.mcap"
    io.write_log(log, path, extra_channels=[scene])
    ts = t["timestamp"].to_numpy()
    lo, hi = int(ts[50]), int(ts[150])  # inclusive in @mcap/core; times recur in each episode
    got = _node(node_modules, path, lo, hi)

    # what the table says the file holds, message by message
    want: list[list[Any]] = []
    for i in range(len(t)):
        row, ep, lt = t.iloc[i], int(t["episode"].iloc[i]), str(int(ts[i]))
        cmd = {"episode": ep, "v": float(row["u.v"]), "phi": float(row["u.phi"])}
        want.append(["/cmd", "cvatool.Command", lt, cmd])
        ball = {
            k: None if np.isnan(row[f"y.ball.{k}"]) else float(row[f"y.ball.{k}"])
            for k in ("xc", "yc")
        }
        if any(v is not None for v in ball.values()):
            want.append(["/obs/ball", "cvatool.Observation.ball", lt, {"episode": ep, **ball}])
        reward = {"episode": ep, "reward": float(row["reward"]), "done": bool(row["done"])}
        want.append(["/reward", "cvatool.Reward", lt, reward])
        truth = {"episode": ep, "x": float(row["truth.ball.x"])}
        want.append(["/truth/ball", "cvatool.Truth.ball", lt, truth])
        if i % 4 == 0:
            want.append(["/scene", "foxglove.SceneUpdate", lt, {"step": float(i)}])

    def decoded(rows: list[list[Any]]) -> list[tuple[str, str, int, str]]:
        return sorted(
            (topic, schema, int(lt), json.dumps(json.loads(data, parse_int=float), sort_keys=True))
            for topic, schema, lt, data in rows
        )

    expect: list[list[Any]] = [[a, b, c, json.dumps(d)] for a, b, c, d in want]
    assert decoded(got["all"]) == decoded(expect)
    assert [int(m[2]) for m in got["all"]] == sorted(int(m[2]) for m in got["all"])
    in_range = [m for m in expect if lo <= int(m[2]) <= hi]
    assert len(in_range) > 0 and decoded(got["range"]) == decoded(in_range)
    assert decoded(got["topics"]) == decoded([m for m in expect if m[0] == "/obs/ball"])
    assert pd.Series([m[0] for m in got["all"]]).value_counts()["/cmd"] == len(t)


def test_foxglove_reads_a_sim_log_with_its_foxglove_topics(
    tmp_path: Path, node_modules: Path
) -> None:
    """A sim log with Foxglove topics and pictures: @mcap/core finds every topic, each message
    under its Foxglove schema name at its step's time, and the bytes cvatool wrote."""
    from cvatool.sim import run
    from cvatool.sim.foxglove_mcap import foxglove_channels

    log = run("explore", "random", episodes=2, steps=25, seed=1)
    path = tmp_path / "sim.mcap"
    io.write_log(log, path, extra_channels=foxglove_channels(log, render=["camera"]))
    ts = log.table["timestamp"].to_numpy()
    got = _node(node_modules, path, int(ts[0]), int(ts[-1]))
    by_topic: dict[str, list[list[str]]] = {}
    for m in got["all"]:
        by_topic.setdefault(m[0], []).append(m)
    schemas = {t: {m[1] for m in ms} for t, ms in by_topic.items()}
    assert schemas["/camera/calibration"] == {"foxglove.CameraCalibration"}
    assert schemas["/camera/annotations"] == {"foxglove.ImageAnnotations"}
    assert schemas["/camera/image"] == {"foxglove.CompressedImage"}
    assert schemas["/scene"] == {"foxglove.SceneUpdate"}
    assert schemas["/tf"] == {"foxglove.FrameTransforms"}
    assert schemas["/truth/ball"] == {"cvatool.Truth.ball"}
    for topic in ("/camera/annotations", "/camera/image", "/tf"):
        assert [int(m[2]) for m in by_topic[topic]] == ts.tolist()
    assert len(by_topic["/scene"]) == len(by_topic["/camera/calibration"]) == 2
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        ours = sorted(
            (c.topic, m.log_time, m.data.decode()) for _, c, m in make_reader(f).iter_messages()
        )
    assert sorted((m[0], int(m[2]), m[3]) for m in got["all"]) == ours


def test_foxglove_reads_a_prediction_file(tmp_path: Path, make_log, node_modules: Path) -> None:
    """`predict -o pred.mcap`'s form: @mcap/core finds /obs, /pred and /err, the bytes we wrote."""
    from mcap.reader import make_reader

    from cvatool.io.predictions import prediction_log

    log = make_log(rows=300, episodes=2)
    t = log.table
    y = t[["y.ball.xc", "y.ball.yc"]].to_numpy()
    table = t[["timestamp", "episode"]].copy()
    for k, name in enumerate(("xc", "yc")):
        pred = np.r_[np.nan, y[:-1, k]]  # a made-up one-step prediction
        table[f"y.ball.{name}"], table[f"pred.ball.{name}"] = y[:, k], pred
        table[f"err.ball.{name}"] = y[:, k] - pred
    path = tmp_path / "pred.mcap"
    pred_log, channels = prediction_log(table, path)
    io.write_log(pred_log, path, extra_channels=channels)
    ts = table["timestamp"].to_numpy()
    got = _node(node_modules, path, int(ts[0]), int(ts[-1]))
    assert {m[0]: m[1] for m in got["all"]} == {
        "/obs/ball": "cvatool.Observation.ball",
        "/pred/ball": "cvatool.Prediction.ball",
        "/err/ball": "cvatool.PredictionError.ball",
    }
    with open(path, "rb") as f:
        ours = sorted(
            (c.topic, m.log_time, m.data.decode()) for _, c, m in make_reader(f).iter_messages()
        )
    assert sorted((m[0], int(m[2]), m[3]) for m in got["all"]) == ours
    assert sum(m[0] == "/pred/ball" for m in got["all"]) == int(
        (~np.isnan(table[["pred.ball.xc", "pred.ball.yc"]].to_numpy())).any(axis=1).sum()
    )

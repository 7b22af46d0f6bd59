"""Foxglove topics in sim MCAP logs (`cvatool sim --foxglove/--render`), message by message."""

from __future__ import annotations

import base64
import io as stdio
import json
import re
from pathlib import Path
from typing import Any

import jsonschema
import numpy as np
import pandas as pd
import pytest
from mcap.reader import make_reader
from npm_helpers import foxglove_schemas
from typer.testing import CliRunner

from cvatool import io
from cvatool.cli import app
from cvatool.contract import Log
from cvatool.errors import LogError, OptionError
from cvatool.sim import foxglove as fx
from cvatool.sim import run
from cvatool.sim.foxglove_mcap import check_output, foxglove_channels, sim_settings
from cvatool.sim.render import Renderer, Snapshot
from cvatool.sim.settings import Settings

SIM = [
    "sim",
    "--task",
    "explore",
    "--opponent",
    "random",
    "--episodes",
    "2",
    "--steps",
    "30",
    "--seed",
    "3",
]
FOXGLOVE = {
    "/camera/calibration": "foxglove.CameraCalibration",
    "/camera/annotations": "foxglove.ImageAnnotations",
    "/scene": "foxglove.SceneUpdate",
    "/tf": "foxglove.FrameTransforms",
    "/tf_static": "foxglove.FrameTransforms",
}


def invoke(*args: str) -> Any:
    return CliRunner().invoke(app, list(args))


def messages(path: Path) -> list[tuple[str, str, int, bytes]]:
    """(topic, schema name, log time, data) of every message, read with the `mcap` package."""
    with open(path, "rb") as f:
        return [
            (c.topic, s.name if s is not None else "", m.log_time, m.data)
            for s, c, m in make_reader(f).iter_messages(log_time_order=False)
        ]


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The same simulation written plain, with Foxglove topics, and rendered both ways."""
    folder = tmp_path_factory.mktemp("fox")
    out = {}
    for name, extra in (
        ("plain", ["--no-foxglove"]),
        ("foxglove", []),  # the default for an .mcap output
        ("render", ["--render", "--render-mode", "camera", "--render-mode", "top"]),
    ):
        out[name] = folder / f"{name}.mcap"
        r = invoke(*SIM, *extra, "-o", str(out[name]))
        assert r.exit_code == 0, r.stderr
    return out


def test_plain_sim_has_no_foxglove_topics_and_the_log_is_unchanged(written):
    plain = {t for t, s, _, _ in messages(written["plain"])}
    assert not any(s.startswith("foxglove.") for _, s, _, _ in messages(written["plain"]))
    assert {"/cmd", "/reward", "/truth/learner", "/truth/agent", "/truth/ball"} <= plain
    base = io.read_log(written["plain"])
    for name in ("foxglove", "render"):  # the topics ride along; the log reads back the same
        back = io.read_log(written[name])
        pd.testing.assert_frame_equal(back.table, base.table)
        assert back.metadata == base.metadata


def test_foxglove_topics_are_where_foxglove_looks(written):
    log = io.read_log(written["plain"]).table
    times = log["timestamp"].to_numpy()
    firsts = times[log["episode"].diff().fillna(1).to_numpy() != 0].tolist()
    got: dict[str, list[tuple[str, int, dict[str, Any]]]] = {}
    for topic, schema, t, data in messages(written["render"]):
        if schema.startswith("foxglove."):
            got.setdefault(topic, []).append((schema, t, json.loads(data)))
    assert set(got) == {*FOXGLOVE, "/camera/image", "/top/image"}
    for topic, items in got.items():
        want = FOXGLOVE.get(topic, "foxglove.CompressedImage")
        assert {s for s, _, _ in items} == {want}, topic
        stamps = [t for _, t, _ in items]
        # every message is at its step's log time, and its own stamp says the same
        assert all(m["timestamp"] == fx.stamp(t) for _, t, m in items if "timestamp" in m)
        assert stamps == (
            firsts if topic in ("/camera/calibration", "/scene", "/tf_static") else times.tolist()
        ), topic
    # the poses: /tf puts each object where the contract's truth columns say (to 1 um)
    row = log.iloc[17]
    tf = {x["child_frame_id"]: x["translation"] for x in got["/tf"][17][2]["transforms"]}
    um = 0.5e-6 * (1 + 1e-9)
    for obj, axis in (("learner", "x"), ("learner", "y"), ("agent", "x"), ("ball", "y")):
        assert abs(tf[obj][axis] - row[f"truth.{obj}.{axis}"]) <= um, (obj, axis)
    # the pictures are the renderer's for the row's truth
    snap = Snapshot.from_truth(
        {str(k): float(v) for k, v in row.items() if str(k).startswith("truth.")}
    )
    import matplotlib.image as mpimg

    for topic, frame, draw in (
        ("/camera/image", fx.CAMERA, lambda r: r.camera(snap)),
        ("/top/image", fx.TOP_VIEW, None),
    ):
        msg = got[topic][17][2]
        assert msg["format"] == "png" and msg["frame_id"] == frame
        rgb = np.rint(
            mpimg.imread(stdio.BytesIO(base64.b64decode(msg["data"])), format="png")[..., :3] * 255
        ).astype(np.uint8)
        if draw is not None:
            assert np.array_equal(rgb, draw(Renderer()))
        else:
            assert rgb.shape == Renderer().top(snap).shape


def test_every_foxglove_message_follows_the_shipped_schema(written):
    kinds = validate_all(written["render"], fx.schema)
    assert kinds == set(FOXGLOVE.values()) | {"foxglove.CompressedImage"}
    n = sum(s.startswith("foxglove.") for _, s, _, _ in messages(written["render"]))
    assert n == 4 * 60 + 2 * 3  # 4 topics every step, 3 at each episode's first


def test_every_foxglove_message_follows_the_npm_package(written, pytestconfig, tmp_path_factory):
    schemas = foxglove_schemas(pytestconfig, tmp_path_factory)
    kinds = validate_all(written["render"], schemas)
    assert kinds == set(FOXGLOVE.values()) | {"foxglove.CompressedImage"}


def validate_all(path: Path, schemas: Any) -> set[str]:
    """Validate every foxglove.* message of a file against ``schemas[name]``; their names."""
    validators: dict[str, Any] = {}
    kinds = set()
    for _, schema, _, data in messages(path):
        if schema.startswith("foxglove."):
            if schema not in validators:
                doc = schemas(schema) if callable(schemas) else schemas[schema]
                validators[schema] = jsonschema.validators.validator_for(doc)(doc)
            validators[schema].validate(json.loads(data))
            kinds.add(schema)
    return kinds


def _one_line(text: str) -> str:
    """The words of an error, without the frame rich may draw around a usage error."""
    return " ".join(re.sub(r"[│╭╮╰╯─]", " ", text).split())


@pytest.mark.parametrize(
    ("args", "flag", "message"),
    [
        (["--render", "-o", "x.parquet"], "--render", "rendered images need an .mcap output"),
        (["--foxglove", "-o", "x.pq"], "--foxglove", "Foxglove topics need an .mcap output"),
        (["--foxglove", "-o", "-"], "--foxglove", "Foxglove topics need an .mcap output"),
        (
            ["--render-mode", "film", "-o", "x.mcap"],
            "--render-mode",
            "'film' is not one of camera, top",
        ),
        (
            ["--no-foxglove", "--render", "-o", "x.mcap"],
            "--foxglove",
            "rendered images are Foxglove topics",
        ),
    ],
)
def test_bad_foxglove_options_are_usage_errors(args, flag, message, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = invoke("sim", "--steps", "5", *args)
    assert r.exit_code == 2
    text = _one_line(r.stderr)
    assert message in text and flag in text, text
    assert "Traceback" not in r.stderr
    assert list(tmp_path.iterdir()) == []  # nothing simulated, nothing written


def test_library_checks():
    assert check_output("mcap", foxglove=None) is True  # the default for MCAP
    assert check_output("parquet", foxglove=None) is False  # Parquet holds the columns only
    assert check_output("mcap", foxglove=False) is False
    assert check_output("mcap", foxglove=None, render=["top"]) is True
    assert check_output("parquet", foxglove=False) is False
    with pytest.raises(OptionError) as err:
        check_output("parquet", foxglove=None, render=["camera"])
    assert err.value.name == "render"
    log = run("explore", "none", episodes=1, steps=5, seed=0)
    assert sim_settings(log) == Settings()
    with pytest.raises(LogError, match="no cvatool.sim.settings"):
        foxglove_channels(Log(table=log.table, metadata={}, source="x.parquet"))
    bare = run("explore", "none", episodes=1, steps=5, seed=0, truth=False)
    assert [c.topic for c in foxglove_channels(bare)] == [
        "/camera/calibration",
        "/camera/annotations",
    ]
    with pytest.raises(LogError, match="truth"):
        foxglove_channels(bare, render=["camera"])
    broken = Log(table=log.table, metadata={"cvatool.sim.settings": "{"}, source="y.mcap")
    with pytest.raises(LogError, match="y.mcap.*bad cvatool.sim.settings"):
        foxglove_channels(broken)


def foxglove_messages(path: Path) -> list[tuple[str, int, bytes]]:
    return [(t, lt, d) for t, s, lt, d in messages(path) if s.startswith("foxglove.")]


def test_convert_rebuilds_a_sim_logs_foxglove_topics(written, tmp_path):
    # Parquet holds only the columns; back to MCAP, the topics are those sim wrote (same bytes)
    pq, again = tmp_path / "x.parquet", tmp_path / "again.mcap"
    assert invoke("convert", str(written["foxglove"]), str(pq)).exit_code == 0
    r = invoke("convert", str(pq), str(again))
    assert r.exit_code == 0, r.stderr
    assert foxglove_messages(again) == foxglove_messages(written["foxglove"])
    pd.testing.assert_frame_equal(io.read_log(again).table, io.read_log(pq).table)
    # opted out; and a log that is not a simulator's gets none by default, an error if asked
    bare = tmp_path / "bare.mcap"
    assert invoke("convert", "--no-foxglove", str(pq), str(bare)).exit_code == 0
    assert foxglove_messages(bare) == []
    log = io.read_log(pq)
    plain = tmp_path / "plain.parquet"
    meta = {k: v for k, v in log.metadata.items() if k != "cvatool.sim.settings"}
    io.write_log(Log(table=log.table, metadata=meta, source="x"), plain)
    out = tmp_path / "plain.mcap"
    assert invoke("convert", str(plain), str(out)).exit_code == 0
    assert foxglove_messages(out) == []
    r = invoke("convert", "--foxglove", str(plain), str(tmp_path / "no.mcap"))
    assert r.exit_code == 1 and "cvatool.sim.settings" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "no.mcap").exists()
    r = invoke("convert", "--foxglove", str(pq), str(tmp_path / "no.parquet"))
    assert r.exit_code == 2 and "need an .mcap output" in _one_line(r.stderr)

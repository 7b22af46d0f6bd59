"""Foxglove messages: valid against @foxglove/schemas, and geometrically right."""

from __future__ import annotations

import base64
import io
import json
import math
from pathlib import Path
from typing import Any

import jsonschema
import numpy as np
import pytest
from npm_helpers import foxglove_schemas

from cvatool.sim import foxglove as fx
from cvatool.sim.camera import CameraGeometry, project
from cvatool.sim.render import PALETTE, Renderer, Snapshot
from cvatool.sim.settings import Settings

S = Settings()
SNAP = Snapshot((-0.5, 0.1, 0.15), (0.4, 0.15), (0.9, -0.35, 2.6))
FEATURES = {
    "y.ball.xc": 120.5,
    "y.ball.yc": 100.25,
    "y.goal.xl": 50.0,
    "y.goal.xr": 90.0,
    "y.goal.yul": 30.0,
    "y.goal.yur": 31.0,
    "y.goal.ybl": 60.0,
    "y.goal.ybr": 61.0,
    "y.line.xl": 10.0,
    "y.line.yl": 20.0,
    "y.line.xr": float("nan"),
    "y.line.yr": 22.0,
    "y.agent.m1x": 200.0,
    "y.agent.m1y": 50.0,
    "y.agent.m2x": None,
    "y.agent.m2y": None,
    "y.other.px": 3.0,
    "y.other.py": 4.0,
    "u.v": 1.0,
}
T_NS = 12_345_678_901


def all_messages() -> list[tuple[str, dict[str, Any]]]:
    """(schema name, message) of every kind the module builds, in several variants."""
    r = Renderer(S)
    img = r.camera(SNAP)
    msgs = fx.step_messages(SNAP, FEATURES, T_NS, S, img)  # type: ignore[arg-type]
    msgs.update(fx.episode_messages(S, T_NS))
    msgs["/top/image"] = fx.image(r.top(SNAP), T_NS, frame_id=fx.TOP_VIEW)
    assert set(msgs) == set(fx.TOPICS)
    out = [(fx.TOPICS[t], m) for t, m in msgs.items()]
    out.append(
        (
            "foxglove.CompressedImage",
            fx.compressed_image(fx.png_indexed(r.camera_labels(SNAP), PALETTE), T_NS),
        )
    )
    alone = Snapshot((0.0, 0.0, 0.0), (1.0, 0.0))
    out += [
        ("foxglove.SceneUpdate", fx.scene(S, 0, agent=False)),
        ("foxglove.FrameTransforms", fx.transforms(alone, S, 0)),
        ("foxglove.ImageAnnotations", fx.image_annotations({}, 0)),
        ("foxglove.RawImage", fx.image(img, T_NS, compressed=False)),
    ]
    return out


@pytest.fixture(scope="session")
def npm_schemas(tmp_path_factory, pytestconfig) -> dict[str, dict[str, Any]]:
    """The JSON Schemas of @foxglove/schemas, installed by npm into a cached folder."""
    return foxglove_schemas(pytestconfig, tmp_path_factory)


def test_messages_follow_foxglove_schemas(npm_schemas):
    for name, message in all_messages():
        jsonschema.validate(message, npm_schemas[name])


def test_shipped_schemas_are_the_packages(npm_schemas):
    folder = Path(fx.__file__).parent / "foxglove_schemas"
    shipped = sorted(p.name[:-5] for p in folder.glob("*.json"))
    assert set(fx.TOPICS.values()) | {"foxglove.RawImage"} == set(shipped)
    for name in shipped:
        assert fx.schema(name) == npm_schemas[name], name


def test_messages_follow_shipped_schemas():
    """Without npm: the shipped copies validate the messages, and reject a broken one."""
    for name, message in all_messages():
        jsonschema.validate(message, fx.schema(name))
    broken = fx.calibration(S, 0)
    broken["K"] = broken["K"][:8]
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(broken, fx.schema("foxglove.CameraCalibration"))
    with pytest.raises(KeyError, match="no shipped Foxglove schema 'foxglove.Grid'"):
        fx.schema("foxglove.Grid")


def test_schema_licence_is_shipped():
    folder = Path(fx.__file__).parent / "foxglove_schemas"
    licence = (folder / "LICENSE").read_text()
    assert "MIT License" in licence and "Foxglove Technologies" in licence
    assert fx.SCHEMAS_VERSION in (folder / "README.md").read_text()


def quaternion_matrix(q: dict[str, float]) -> np.ndarray:
    """Rotation matrix of a unit quaternion (the textbook formula)."""
    x, y, z, w = q["x"], q["y"], q["z"], q["w"]
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def test_tf_and_calibration_reproduce_the_camera_model():
    """World points through /tf, /tf_static and K land where camera.project puts them."""
    g = CameraGeometry.from_settings(S)
    moving = fx.transforms(SNAP, S, 0)["transforms"]
    assert "learner_camera" not in {t["child_frame_id"] for t in moving}  # it is static
    static = fx.camera_mount(S, 0)["transforms"]
    tf = {t["child_frame_id"]: t for t in moving + static}
    assert {c: t["parent_frame_id"] for c, t in tf.items()} == {
        "learner": "world",
        "learner_camera": "learner",
        "agent": "world",
        "ball": "world",
    }

    def pose(t: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        v = t["translation"]
        return quaternion_matrix(t["rotation"]), np.array([v["x"], v["y"], v["z"]])

    r1, t1 = pose(tf["learner"])
    r2, t2 = pose(tf["learner_camera"])
    cal = fx.calibration(S, 0)
    k = np.array(cal["K"]).reshape(3, 3)
    assert np.allclose(np.array(cal["P"]).reshape(3, 4)[:, :3], k)
    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.uniform(0, 2, 50), rng.uniform(-1, 1, 50), rng.uniform(0, 0.3, 50)])
    x, y, th = SNAP.learner
    u, v, inside = project(
        g,
        pts[None, :, 0],
        pts[None, :, 1],
        pts[:, 2],
        np.array([x]),
        np.array([y]),
        np.array([math.cos(th)]),
        np.array([math.sin(th)]),
    )
    for p, uu, vv, ok in zip(pts, u[0], v[0], inside[0], strict=True):
        body = r1.T @ (p - t1)
        cam = r2.T @ (body - t2)
        pix = k @ cam
        if ok:
            # K's pixel centres are integers (ROS), the camera model's at half-integers
            assert pix[2] > 0
            assert np.allclose(pix[:2] / pix[2], [uu - 0.5, vv - 0.5], atol=1e-9)
    # the opponent's frame: its body box centre, seen from world
    ra, ta = pose(tf["agent"])
    assert np.allclose(ta, [0.9, -0.35, 0.0])
    assert np.allclose(ra @ [1, 0, 0], [math.cos(2.6), math.sin(2.6), 0])
    rb, tb = pose(tf["ball"])  # the ball's frame: at its centre, world's axes
    assert np.allclose(tb, [0.4, 0.15, S.ball.radius]) and np.allclose(rb, np.eye(3))


def test_annotations_show_observed_features_only():
    ann = fx.image_annotations(FEATURES, T_NS)  # type: ignore[arg-type]
    pts = [(p["type"], [(q["x"], q["y"]) for q in p["points"]]) for p in ann["points"]]
    assert (1, [(120.5, 100.25)]) in pts  # the ball's centre, ringed
    assert ann["circles"][0]["position"] == {"x": 120.5, "y": 100.25}
    goal = [(50.0, 30.0), (90.0, 31.0), (90.0, 61.0), (50.0, 60.0)]
    assert (1, goal) in pts and (2, goal) in pts  # corners and their closed outline
    assert (1, [(10.0, 20.0)]) in pts  # the line's seen end only; no segment to a NaN end
    assert (1, [(200.0, 50.0)]) in pts  # one marker seen, the other None
    assert (1, [(3.0, 4.0)]) in pts  # another agent's px/py pair
    assert not any(t == 3 for t, _ in pts)
    assert {t["text"] for t in ann["texts"]} == {"ball", "goal", "line", "agent", "other"}
    colours = {json.dumps(p["outline_color"]) for p in ann["points"] if p["type"] == 1}
    assert len(colours) == 5  # a colour per agent
    assert ann["timestamp"] == {"sec": 12, "nsec": 345_678_901}


def test_scene_holds_every_object():
    ents = {e["id"]: e for e in fx.scene(S, T_NS)["entities"]}
    assert set(ents) == {"field", "ball", "learner", "agent"}
    # what moves is frame-locked to its /tf frame, so the scene is constant
    for name in ("ball", "learner", "agent"):
        assert ents[name]["frame_id"] == name and ents[name]["frame_locked"]
    ball = ents["ball"]["spheres"][0]
    assert ball["pose"]["position"] == {"x": 0.0, "y": 0.0, "z": 0.0}
    assert ball["size"]["x"] == 2 * S.ball.radius
    assert len(ents["field"]["cubes"]) == 8  # floor, 5 wall pieces, goal, line
    assert ents["field"]["frame_id"] == "world"
    assert len(ents["agent"]["spheres"]) == 2  # the markers
    goal = ents["field"]["cubes"][6]
    assert goal["size"]["y"] == S.field.goal_width and goal["color"]["b"] > 0.8
    assert "agent" not in {e["id"] for e in fx.scene(S, 0, agent=False)["entities"]}


def test_images_decode_to_the_rendered_frame():
    import matplotlib.image as mpimg

    img = Renderer(S).camera(SNAP)
    msg = fx.image(img, T_NS)
    assert msg["format"] == "png"
    decoded = mpimg.imread(io.BytesIO(base64.b64decode(msg["data"])), format="png")
    assert np.array_equal(np.rint(decoded[..., :3] * 255).astype(np.uint8), img)
    raw = fx.image(img, T_NS, compressed=False)
    data = np.frombuffer(base64.b64decode(raw["data"]), np.uint8)
    assert np.array_equal(data.reshape(raw["height"], raw["step"] // 3, 3), img)
    noise = np.random.default_rng(0).integers(0, 256, (7, 5, 3), dtype=np.uint8)
    back = mpimg.imread(io.BytesIO(fx.png(noise, level=9)), format="png")
    assert np.array_equal(np.rint(back[..., :3] * 255).astype(np.uint8), noise)
    with pytest.raises(ValueError, match="uint8"):
        fx.png(img.astype(np.float64))


def test_indexed_png_decodes_to_the_palette_colours():
    """png_indexed(labels, palette) decodes (Pillow, through matplotlib) to palette[labels]."""
    import matplotlib.image as mpimg

    r = Renderer(S)
    labels = r.camera_labels(SNAP).copy()
    assert len(np.unique(labels)) >= 4  # the staged scene shows several things
    back = mpimg.imread(io.BytesIO(fx.png_indexed(labels, PALETTE)), format="png")
    assert np.array_equal(np.rint(back[..., :3] * 255).astype(np.uint8), r.camera(SNAP))
    rng = np.random.default_rng(1)
    noise = rng.integers(0, 256, (5, 7), dtype=np.uint8)
    palette = rng.integers(0, 256, (256, 3), dtype=np.uint8)
    back = mpimg.imread(io.BytesIO(fx.png_indexed(noise, palette, level=9)), format="png")
    assert np.array_equal(np.rint(back[..., :3] * 255).astype(np.uint8), palette[noise])
    with pytest.raises(ValueError, match="label image"):
        fx.png_indexed(labels.astype(np.int64), PALETTE)
    with pytest.raises(ValueError, match="palette"):
        fx.png_indexed(labels, np.zeros((300, 3), np.uint8))


def test_stamps():
    assert fx.stamp(0) == {"sec": 0, "nsec": 0}
    assert fx.stamp(1_000_000_001) == {"sec": 1, "nsec": 1}
    with pytest.raises(ValueError, match="negative"):
        fx.stamp(-1)


def test_layout_opens_the_sim_topics():
    """docs/foxglove-layout.json: Foxglove's layout structure, over topics the sim writes."""
    from cvatool.sim import feature_names

    root = Path(__file__).resolve().parents[1]
    layout = json.loads((root / "docs" / "foxglove-layout.json").read_text())
    assert set(layout) >= {"configById", "globalVariables", "userNodes", "playbackConfig", "layout"}
    leaves: list[str] = []

    def walk(node):
        if isinstance(node, str):
            leaves.append(node)
            return
        assert node["direction"] in ("row", "column") and 0 < node["splitPercentage"] < 100
        walk(node["first"])
        walk(node["second"])

    walk(layout["layout"])
    panels = layout["configById"]
    assert sorted(leaves) == sorted(panels)
    kinds = {pid.split("!")[0] for pid in panels}
    assert kinds == {"Image", "3D", "Plot"}
    columns = set(feature_names(True)) | {"u.v", "u.phi"}
    plotted = set()
    for pid, cfg in panels.items():
        kind = pid.split("!")[0]
        if kind == "Image":
            mode = cfg["imageMode"]
            assert fx.TOPICS[mode["imageTopic"]] == "foxglove.CompressedImage"
            assert fx.TOPICS[mode["calibrationTopic"]] == "foxglove.CameraCalibration"
            assert [fx.TOPICS[t] for t in mode["annotations"]] == ["foxglove.ImageAnnotations"]
        elif kind == "3D":
            assert cfg["followTf"] == fx.WORLD
            shown = {t for t, v in cfg["topics"].items() if v["visible"]}
            assert shown == {"/scene", "/camera/calibration"}  # the field and the camera's view
        else:
            assert cfg["xAxisVal"] == "timestamp"
            for path in cfg["paths"]:
                assert path["enabled"] and path["timestampMethod"] in ("receiveTime", "headerStamp")
                topic, field = path["value"].rsplit(".", 1)
                column = f"u.{field}" if topic == "/cmd" else f"y.{topic[5:]}.{field}"
                assert topic == "/cmd" or topic.startswith("/obs/")
                assert column in columns
                plotted.add(column)
    assert plotted == columns  # u and every feature


def test_predict_layout_plots_the_prediction_topics():
    """docs/foxglove-predict-layout.json: Plot panels over the topics `predict -o pred.mcap`
    writes for the ball (observed, predicted, error of each feature)."""
    from cvatool.io.predictions import prediction_topics
    from cvatool.sim import feature_names

    root = Path(__file__).resolve().parents[1]
    layout = json.loads((root / "docs" / "foxglove-predict-layout.json").read_text())
    leaves: list[str] = []

    def walk(node):
        if isinstance(node, str):
            leaves.append(node)
            return
        assert node["direction"] in ("row", "column") and 0 < node["splitPercentage"] < 100
        walk(node["first"])
        walk(node["second"])

    walk(layout["layout"])
    assert sorted(leaves) == sorted(layout["configById"])
    ball = [c for c in feature_names(True) if c.startswith("y.ball.")]
    topics = prediction_topics(ball)
    plotted = set()
    for pid, cfg in layout["configById"].items():
        assert pid.startswith("Plot!") and cfg["xAxisVal"] == "timestamp"
        for path in cfg["paths"]:
            topic, field = path["value"].rsplit(".", 1)
            assert path["enabled"] and field in topics[topic], path["value"]
            plotted.add(path["value"])
    assert plotted == {f"{t}.{f}" for t, fields in topics.items() for f in fields}

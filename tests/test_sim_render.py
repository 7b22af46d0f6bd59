"""The renderer against the camera model that makes the features (cvatool.sim.camera)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cvatool.sim.camera import CameraGeometry, observe, project
from cvatool.sim.render import (
    AGENT,
    AGENT_FRONT,
    AGENT_TOP,
    BALL,
    COLOURS,
    FIELD,
    GOAL,
    LINE,
    MARKER,
    Renderer,
    Snapshot,
)
from cvatool.sim.settings import Settings

S = Settings().with_overrides({"camera.noise_px": 0.0})
R = Renderer(S)
G = CameraGeometry.from_settings(S)
BODY = (AGENT, AGENT_TOP, AGENT_FRONT)


def features(snap: Snapshot) -> dict[str, float]:
    """The noise-free features of the camera model for one snapshot."""
    x, y, th = snap.learner
    cam = (np.array([x]), np.array([y]), np.array([math.cos(th)]), np.array([math.sin(th)]))
    ball = (np.array([snap.ball[0]]), np.array([snap.ball[1]]))
    other = None
    if snap.agent is not None:
        ax, ay, ath = snap.agent
        other = (
            np.array([ax]),
            np.array([ay]),
            np.array([math.cos(ath)]),
            np.array([math.sin(ath)]),
        )
    f = observe(G, np.random.default_rng(0), cam, ball, other, snap.agent is not None)[0]
    names = [
        "ball.xc",
        "ball.yc",
        "goal.xl",
        "goal.xr",
        "goal.yul",
        "goal.yur",
        "goal.ybl",
        "goal.ybr",
        "line.xl",
        "line.yl",
        "line.xr",
        "line.yr",
        "agent.m1x",
        "agent.m1y",
        "agent.m2x",
        "agent.m2y",
    ]
    return dict(zip(names, f.tolist(), strict=False))


def label_at(lab: np.ndarray, x: float, y: float) -> int:
    """The label of the pixel containing the image point (x, y) (camera-model convention)."""
    return int(lab[int(math.floor(y)), int(math.floor(x))])


def random_snaps(n: int, seed: int, agent: bool = False):
    rng = np.random.default_rng(seed)
    out: list[Any] = []
    while len(out) < n:
        lx, ly = rng.uniform(-1.8, 1.8), rng.uniform(-1.1, 1.1)
        th = rng.uniform(-math.pi, math.pi)
        bx, by = rng.uniform(-1.9, 1.9), rng.uniform(-1.2, 1.2)
        if math.hypot(bx - lx, by - ly) < 0.3:
            continue
        opp = None
        if agent:
            ax, ay = rng.uniform(-1.8, 1.8), rng.uniform(-1.1, 1.1)
            if math.hypot(ax - lx, ay - ly) < 0.3 or math.hypot(ax - bx, ay - by) < 0.3:
                continue
            opp = (ax, ay, rng.uniform(-math.pi, math.pi))
        out.append(Snapshot((lx, ly, th), (bx, by), opp))
    return out


def ellipse_centre(snap: Snapshot) -> tuple[float, float]:
    """Centre of the image of the ball, a sphere, from the textbook construction.

    The ball's silhouette is a cone around the ray to its centre with half-angle
    asin(r / D); on the normalised image plane its image is an ellipse whose
    major axis lies on the line from the principal point through the centre's
    image, between tan(alpha - rho) and tan(alpha + rho) (alpha = the centre
    ray's angle off the optical axis).  The pixel scaling is affine, so the
    ellipse's centre maps to the pixel ellipse's centre.
    """
    r = S.ball.radius
    x, y, th = snap.learner
    rel = np.array([snap.ball[0] - x, snap.ball[1] - y, r - G.cam_z])
    c, s = math.cos(th), math.sin(th)
    ahead, left, up = rel[0] * c + rel[1] * s, rel[1] * c - rel[0] * s, rel[2]
    xc = -left
    yc = ahead * G.sin_tilt - up * G.cos_tilt
    zc = ahead * G.cos_tilt + up * G.sin_tilt
    d = math.sqrt(xc * xc + yc * yc + zc * zc)
    rho = math.asin(r / d)
    u, v = xc / zc, yc / zc
    q = math.hypot(u, v)
    alpha = math.atan(q)
    mid = 0.5 * (math.tan(alpha + rho) + math.tan(alpha - rho))
    du, dv = (u / q, v / q) if q > 0 else (0.0, 0.0)
    return G.cx + G.fx * mid * du, G.cy + G.fy * mid * dv


def test_ball_is_drawn_where_its_feature_is():
    checked = far = 0
    for snap in random_snaps(400, seed=1):
        f = features(snap)
        lab = R.camera_labels(snap)
        rows, cols = np.nonzero(lab == BALL)
        if math.isnan(f["ball.xc"]):
            continue
        # the pixel containing the feature shows the ball
        assert label_at(lab, f["ball.xc"], f["ball.yc"]) == BALL
        if (
            rows.min() == 0
            or cols.min() == 0
            or rows.max() == R.height - 1
            or cols.max() == R.width - 1
        ):
            continue  # cut by the border: the centroid moves
        u, v = cols.mean() + 0.5, rows.mean() + 0.5
        eu, ev = ellipse_centre(snap)
        assert math.hypot(u - eu, v - ev) < 0.35
        checked += 1
        distance = math.hypot(snap.ball[0] - snap.learner[0], snap.ball[1] - snap.learner[1])
        if distance >= 1.5:
            assert math.hypot(u - f["ball.xc"], v - f["ball.yc"]) < 1.0
            far += 1
    assert checked >= 40 and far >= 15


def test_ball_silhouette_is_the_sphere():
    """A pixel shows the ball iff its ray is within asin(r / D) of the centre's ray."""
    r = S.ball.radius
    snap = Snapshot((0.0, 0.0, 0.2), (0.8, 0.3))
    lab = R.camera_labels(snap)
    xs = (np.arange(R.width) + 0.5 - G.cx) / G.fx
    ys = (np.arange(R.height) + 0.5 - G.cy) / G.fy
    d = np.stack(np.broadcast_arrays(xs[None, :], ys[:, None], np.ones((1, 1))), axis=-1)
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    rel = np.array([0.8, 0.3, r - G.cam_z])
    c, s = math.cos(0.2), math.sin(0.2)
    ahead, left = rel[0] * c + rel[1] * s, rel[1] * c - rel[0] * s
    centre = np.array(
        [-left, ahead * G.sin_tilt - rel[2] * G.cos_tilt, ahead * G.cos_tilt + rel[2] * G.sin_tilt]
    )
    angle = np.arccos(np.clip(d @ (centre / np.linalg.norm(centre)), -1, 1))
    rho = math.asin(r / np.linalg.norm(centre))
    pixel = 1.5 / G.fx  # an angle larger than one pixel's
    inside, outside = angle < rho - pixel, angle > rho + pixel
    assert inside.sum() > 500
    assert (lab[inside] == BALL).all() and (lab[outside] != BALL).all()


def test_goal_and_line_are_drawn_between_their_features():
    x: Any
    y: Any
    snap = Snapshot((0.2, 0.1, -0.05), (-1.5, 0.0))  # facing the goal from 1.8 m
    f = features(snap)
    assert not math.isnan(f["goal.xl"]) and not math.isnan(f["line.xl"])
    lab = R.camera_labels(snap)
    rows, cols = np.nonzero(lab == GOAL)
    # the goal's image is the quadrilateral of its four corners, whose projections make the
    # features (xl is the mean x of the two left corners, yul the upper left corner's y, ...)
    x, y, _ = project(
        G,
        G.static_x[None, :4],
        G.static_y[None, :4],
        G.point_z[1:5],
        np.array([0.2]),
        np.array([0.1]),
        np.array([math.cos(-0.05)]),
        np.array([math.sin(-0.05)]),
    )
    x, y = x[0], y[0]  # corners ul, bl, ur, br
    assert np.allclose(
        [(x[0] + x[1]) / 2, (x[2] + x[3]) / 2, y[0], y[2], y[1], y[3]],
        [f[f"goal.{k}"] for k in ("xl", "xr", "yul", "yur", "ybl", "ybr")],
    )
    assert abs(cols.min() + 0.5 - x.min()) < 1 and abs(cols.max() + 0.5 - x.max()) < 1
    assert abs(rows.min() + 0.5 - y.min()) < 1 and abs(rows.max() + 0.5 - y.max()) < 1
    assert label_at(lab, x.mean(), y.mean()) == GOAL
    for t in (0.1, 0.5, 0.9):  # the line is painted along the segment between its ends
        x = f["line.xl"] + t * (f["line.xr"] - f["line.xl"])
        y = f["line.yl"] + t * (f["line.yr"] - f["line.yl"])
        assert LINE in lab[int(y) - 1 : int(y) + 2, int(x)].tolist()
    assert (lab[-1] == FIELD).all()  # the floor just ahead


def test_opponent_and_its_markers_are_where_the_features_are():
    snap = Snapshot((-1.0, 0.0, 0.0), (1.5, 1.0), (-0.1, 0.15, 2.0))
    f = features(snap)
    assert not math.isnan(f["agent.m1x"]) and not math.isnan(f["agent.m2x"])
    lab = R.camera_labels(snap)
    assert label_at(lab, f["agent.m1x"], f["agent.m1y"]) == MARKER
    assert label_at(lab, f["agent.m2x"], f["agent.m2y"]) == MARKER
    assert np.isin(lab, BODY).sum() > 200


def test_nothing_is_drawn_for_what_is_out_of_view():
    # the ball, the opponent and the goal all behind the learner, who faces the back wall
    snap = Snapshot((0.0, 0.0, math.pi), (1.0, 0.2), (0.8, -0.4, 0.0))
    f = features(snap)
    assert all(math.isnan(v) for v in f.values())
    lab = R.camera_labels(snap)
    for label in (BALL, GOAL, LINE, MARKER, *BODY):
        assert not (lab == label).any()
    img = R.camera(snap)
    for name in ("ball", "goal", "agent", "marker"):
        assert not (img == COLOURS[name]).all(axis=-1).any()


def test_colours_present_where_objects_are_in_view():
    for snap in random_snaps(60, seed=2, agent=True):
        f = features(snap)
        img = R.camera(snap)
        lab = R.camera_labels(snap)

        def has(name: str, img=img) -> bool:
            return bool((img == COLOURS[name]).all(axis=-1).any())

        if not math.isnan(f["ball.xc"]):
            assert has("ball") and label_at(lab, f["ball.xc"], f["ball.yc"]) == BALL
        if not math.isnan(f["goal.xl"]):
            assert has("goal")
        for m in ("m1", "m2"):
            if not math.isnan(f[f"agent.{m}x"]):
                assert has("marker")
                assert label_at(lab, f[f"agent.{m}x"], f[f"agent.{m}y"]) == MARKER
        # the image is exactly the palette of the labels
        assert np.array_equal(
            img,
            np.array(
                [
                    COLOURS[n]
                    for n in (
                        "background",
                        "wall",
                        "field",
                        "goal",
                        "line",
                        "ball",
                        "agent",
                        "agent_top",
                        "agent_front",
                        "marker",
                    )
                ],
                np.uint8,
            )[lab],
        )


def test_occlusion_follows_the_camera_model():
    u: Any
    v: Any
    # over random scenes, the pixel at the ball centre's projection shows the ball exactly
    # when the camera model observes it (its occlusion rule tests the centre)
    compared = hidden = 0
    for snap in random_snaps(1500, seed=5, agent=True):
        x, y, th = snap.learner
        u, v, inside = project(
            G,
            np.array([[snap.ball[0]]]),
            np.array([[snap.ball[1]]]),
            np.array([S.ball.radius]),
            np.array([x]),
            np.array([y]),
            np.array([math.cos(th)]),
            np.array([math.sin(th)]),
        )
        u, v = float(u[0, 0]), float(v[0, 0])
        if not inside[0, 0] or min(u, G.width - u, v, G.height - v) < 1:
            continue
        seen = not math.isnan(features(snap)["ball.xc"])
        shown = label_at(R.camera_labels(snap), u, v)
        assert (shown == BALL) == seen
        compared += 1
        hidden += not seen
    assert compared > 200 and hidden >= 3
    # the opponent stands in front of the ball's near half: centre seen, ball drawn partly
    learner, ball, opp = (-1.0, 0.0, 0.0), (-0.25, 0.3), (-0.5, 0.0, math.pi / 2)
    f = features(Snapshot(learner, ball, opp))
    clear = R.camera_labels(Snapshot(learner, ball)).copy()
    lab = R.camera_labels(Snapshot(learner, ball, opp))
    assert label_at(lab, f["ball.xc"], f["ball.yc"]) == BALL
    assert 0.3 < (lab == BALL).sum() / (clear == BALL).sum() < 0.9
    assert np.isin(lab[clear == BALL], BODY).any()
    # the ball in front of the opponent is drawn over it
    snap = Snapshot((-1.0, 0.0, 0.0), (-0.5, 0.0), (0.2, 0.0, math.pi / 2))
    f = features(snap)
    lab = R.camera_labels(snap)
    assert label_at(lab, f["ball.xc"], f["ball.yc"]) == BALL
    assert np.isin(lab, BODY).any()


def test_top_view_places_every_object():
    snap = Snapshot((-1.0, -0.5, 0.3), (0.5, 0.2), (1.0, 0.6, 2.0))
    trail = [(0.5 - 0.05 * k, 0.2 - 0.02 * k) for k in range(10, 0, -1)]
    img = R.top(snap, trail)
    scale, margin = 100.0, 0.2
    assert img.shape == (
        round((S.field.width + 2 * margin) * scale),
        round((S.field.length + 2 * margin) * scale),
        3,
    )

    def at(x: float, y: float) -> tuple[int, int, int]:
        col = int((x + S.field.length / 2 + margin) * scale)
        row = int((S.field.width / 2 + margin - y) * scale)
        return tuple(img[row, col].tolist())

    assert at(0.5, 0.2) == COLOURS["ball"]
    assert at(-1.0 - 0.1 * math.cos(0.3), -0.5 - 0.1 * math.sin(0.3)) == COLOURS["learner"]
    # the opponent's body beside its rear marker (0.1 m behind its centre), and the marker
    side = (
        1.0 - 0.1 * math.cos(2.0) - 0.07 * math.sin(2.0),
        0.6 - 0.1 * math.sin(2.0) + 0.07 * math.cos(2.0),
    )
    assert at(*side) == COLOURS["agent"]
    assert at(1.0 - 0.1 * math.cos(2.0), 0.6 - 0.1 * math.sin(2.0)) == COLOURS["marker"]
    assert at(S.field.length / 2 + 0.02, 0.0) == COLOURS["goal"]
    assert at(S.field.length / 2 - S.field.line_distance, 0.3) == COLOURS["line"]
    # the trail: reddened field, stronger for the newer positions
    old, new = np.array(at(*trail[0]), float), np.array(at(*trail[-1]), float)
    green = np.array(COLOURS["field"], float)
    assert old[0] > green[0] and new[0] > old[0]
    # the field of view: a floor point in the image is lightened, one behind is not
    seen = (-1.0 + 1.2 * math.cos(0.3), -0.5 + 1.2 * math.sin(0.3))
    behind = (-1.0 - 0.6 * math.cos(0.3), -0.5 - 0.6 * math.sin(0.3))
    x, y, inside = project(
        G,
        np.array([[seen[0], behind[0]]]),
        np.array([[seen[1], behind[1]]]),
        np.zeros(2),
        np.array([-1.0]),
        np.array([-0.5]),
        np.array([math.cos(0.3)]),
        np.array([math.sin(0.3)]),
    )
    assert inside[0].tolist() == [True, False]
    assert all(a > b for a, b in zip(at(*seen), COLOURS["field"], strict=True))
    assert at(*behind) == COLOURS["field"]


def test_fov_floor_matches_the_projection():
    u: Any
    v: Any
    poly = R.fov_floor((0.3, -0.2, 1.0))
    # every vertex projects onto the image border (or is the far cut)
    for x, y in poly:
        u, v, _ = project(
            G,
            np.array([[x]]),
            np.array([[y]]),
            np.zeros(1),
            np.array([0.3]),
            np.array([-0.2]),
            np.array([math.cos(1.0)]),
            np.array([math.sin(1.0)]),
        )
        u, v = float(u[0, 0]), float(v[0, 0])
        on_border = min(abs(u), abs(u - G.width), abs(v), abs(v - G.height)) < 1e-6
        far = math.hypot(x - 0.3, y + 0.2) > 20
        assert on_border or far


def test_settings_resize_the_camera_view():
    s = Settings().with_overrides({"camera.width_px": 64, "camera.height_px": 48})
    img = Renderer(s).camera(Snapshot((0.0, 0.0, 0.0), (1.0, 0.0)))
    assert img.shape == (48, 64, 3) and img.dtype == np.uint8


@pytest.mark.parametrize("camera_height", [0.15, 0.4])
def test_walls_seen_from_below_and_above_their_rim(camera_height):
    s = Settings().with_overrides({"camera.height": camera_height, "camera.tilt_deg": 0.0})
    r = Renderer(s)
    lab = r.camera_labels(Snapshot((0.0, 0.0, math.pi), (1.0, 0.0)))
    # facing the back wall level: the centre row crosses the wall (0.2 m high) only when
    # the camera is below its rim; from above the rim, the horizon shows the room
    centre = lab[r.height // 2 - 1, r.width // 2]
    assert centre == (1 if camera_height < 0.2 else 0)


def test_readme_pictures_are_made_by_the_code():
    """docs/img/*.png are what `make docs-images` makes (pixels compared)."""
    import matplotlib.image as mpimg

    from cvatool.sim.pictures import pictures

    folder = Path(__file__).resolve().parents[1] / "docs" / "img"
    for name, made in zip(("camera.png", "top.png"), pictures(), strict=True):
        committed = np.rint(mpimg.imread(folder / name)[..., :3] * 255).astype(np.uint8)
        assert np.array_equal(committed, made), f"{name} is stale: run make docs-images"


def test_snapshots_from_a_world_and_from_truth_columns():
    from cvatool.sim import VecSoccerEnv

    env = VecSoccerEnv(3, task="explore", opponent="random", seed=0)
    env.reset()
    env.step(np.zeros(3, dtype=np.int64))
    w = env.world
    snap = Snapshot.from_world(w, 2)
    assert snap.learner == (w.rx[2, 0], w.ry[2, 0], w.th[2, 0])
    assert snap.agent == (w.rx[2, 1], w.ry[2, 1], w.th[2, 1]) and snap.ball == (w.bx[2], w.by[2])
    row = {
        "truth.learner.x": 1.0,
        "truth.learner.y": 2.0,
        "truth.learner.theta": 0.5,
        "truth.ball.x": 0.1,
        "truth.ball.y": 0.2,
        "truth.ball.vx": 0.0,
        "truth.agent.x": float("nan"),
        "truth.agent.y": float("nan"),
        "truth.agent.theta": float("nan"),
    }
    assert Snapshot.from_truth(row) == Snapshot((1.0, 2.0, 0.5), (0.1, 0.2), None)
    row.update({"truth.agent.x": -1.0, "truth.agent.y": 0.0, "truth.agent.theta": 3.0})
    assert Snapshot.from_truth(row).agent == (-1.0, 0.0, 3.0)
    with pytest.raises(KeyError):
        Snapshot.from_truth({"truth.ball.x": 0.0})

"""The pinhole camera and the features' NaN rules (cvatool.sim.camera)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from cvatool.sim import Settings
from cvatool.sim.camera import CameraGeometry, feature_names, observe, project

NOISELESS = Settings().with_overrides({"camera.noise_px": 0})
G = CameraGeometry.from_settings(NOISELESS)
FY = 120 / math.tan(math.radians(30))
FX = 128 / math.tan(math.radians(33.5))


def proj_one(px, py, pz, cam=(0.0, 0.0, 0.0)):
    x, y, inside = project(
        G,
        np.array([[px]]),
        np.array([[py]]),
        np.array([pz]),
        np.array([cam[0]]),
        np.array([cam[1]]),
        np.array([math.cos(cam[2])]),
        np.array([math.sin(cam[2])]),
    )
    return x[0, 0], y[0, 0], bool(inside[0, 0])


@pytest.mark.parametrize("dist", [0.3, 0.5, 0.82, 1.0, 2.0, 3.5])
def test_floor_point_straight_ahead_lands_on_the_centre_column(dist):
    x, y, inside = proj_one(dist, 0.0, 0.0)
    # angle below the optical axis: atan(h / D) - 26 deg
    row = 120 + FY * math.tan(math.atan(0.4 / dist) - math.radians(26))
    assert x == pytest.approx(128)
    assert y == pytest.approx(row)
    assert inside


def test_floor_point_on_the_optical_axis_is_the_image_centre():
    d = 0.4 / math.tan(math.radians(26))  # 0.820 m
    x, y, _ = proj_one(d, 0.0, 0.0, cam=(0.0, 0.0, 0.0))
    assert (x, y) == pytest.approx((128, 120))
    # the same with the robot elsewhere, turned by 120 degrees
    th = math.radians(120)
    x, y, _ = proj_one(0.5 + d * math.cos(th), -0.2 + d * math.sin(th), 0.0, (0.5, -0.2, th))
    assert (x, y) == pytest.approx((128, 120))


def test_far_point_at_camera_height_is_above_the_centre_by_the_tilt():
    x, y, inside = proj_one(100.0, 0.0, 0.4)
    assert y == pytest.approx(120 - FY * math.tan(math.radians(26)), abs=1e-9)


def test_left_points_go_left_and_the_edges_match_the_visual_angles():
    # on the optical axis's plane, 33.5 deg to the left of it: the image's left edge
    alpha = math.radians(-26)
    zc, xc = 1.0, -math.tan(math.radians(33.5))
    ahead, up = zc * math.cos(alpha), zc * math.sin(alpha)
    x, y, inside = proj_one(ahead, -xc, 0.4 + up)
    assert (x, y) == pytest.approx((0.0, 120.0), abs=1e-9)
    x2, _, _ = proj_one(1.0, 0.1, 0.0)
    assert x2 == pytest.approx(128 - FX * 0.1 / (1.0 * math.cos(alpha) - 0.4 * math.sin(alpha)))


def test_behind_and_outside_are_not_inside():
    assert not proj_one(-1.0, 0.0, 0.0)[2]
    assert not proj_one(0.1, 0.0, 0.0)[2]  # below the image's bottom edge
    assert not proj_one(1.0, 1.5, 0.0)[2]  # beyond the left edge


def look(cam, ball=(0.0, 0.0), other=None, with_agent=False, settings=NOISELESS):
    g = CameraGeometry.from_settings(settings)

    def pose(p: Any) -> tuple[Any, Any, Any, Any]:
        return (
            np.array([p[0]]),
            np.array([p[1]]),
            np.array([math.cos(p[2])]),
            np.array([math.sin(p[2])]),
        )

    arr = pose(cam)
    oth = None if other is None else pose(other)
    return observe(
        g,
        np.random.default_rng(0),
        arr,
        (np.array([ball[0]]), np.array([ball[1]])),
        oth,
        with_agent,
    )[0]


def named(vec, with_agent=False):
    return dict(zip(feature_names(with_agent), vec, strict=True))


def test_goal_and_line_in_full_view_from_the_field():
    f = named(look((0.2, 0.0, 0.0), ball=(-1.0, 0.0)))
    assert math.isnan(f["y.ball.xc"])
    # goal ahead, centred: symmetric corners, xl left of xr, top above bottom
    assert f["y.goal.xl"] < 128 < f["y.goal.xr"]
    assert f["y.goal.xl"] + f["y.goal.xr"] == pytest.approx(256)
    assert f["y.goal.yul"] == pytest.approx(f["y.goal.yur"])
    assert f["y.goal.yul"] < f["y.goal.ybl"]
    # the line ends, 1.3 m ahead at +-0.5 m, hand-projected
    a = math.radians(-26)
    zc = 1.3 * math.cos(a) - 0.4 * math.sin(a)
    yc = 1.3 * math.sin(a) + 0.4 * math.cos(a)
    assert f["y.line.xl"] == pytest.approx(128 - FX * 0.5 / zc)
    assert f["y.line.xr"] == pytest.approx(128 + FX * 0.5 / zc)
    assert f["y.line.yl"] == pytest.approx(120 + FY * yc / zc)


def test_goal_is_all_nan_unless_four_corners_are_in_view():
    # turned 25 degrees: one goal post leaves the image
    f = named(look((0.2, 0.0, math.radians(25))))
    assert all(math.isnan(f[f"y.goal.{k}"]) for k in ("xl", "xr", "yul", "yur", "ybl", "ybr"))


def test_line_is_nan_unless_both_ends_are_in_view():
    f = named(look((1.0, 0.0, 0.0)))  # 0.5 m from it: ends outside the image's sides
    assert all(math.isnan(f[f"y.line.{k}"]) for k in ("xl", "yl", "xr", "yr"))
    f = named(look((0.5, 0.0, 0.0)))
    assert not any(math.isnan(f[f"y.line.{k}"]) for k in ("xl", "yl", "xr", "yr"))


def test_line_ends_keep_their_world_labels_seen_end_on():
    # looking along the line from beyond its +y end: l (the +y end) is the nearer, lower one
    f = named(look((1.5, 1.2, -math.pi / 2)))
    assert f["y.line.yl"] > f["y.line.yr"]
    assert f["y.line.xl"] == pytest.approx(128) and f["y.line.xr"] == pytest.approx(128)


def test_ball_occluded_by_the_other_robot():
    free = named(look((-1.0, 0.0, 0.0), ball=(0.2, 0.0)), False)
    assert not math.isnan(free["y.ball.xc"])
    hidden = named(look((-1.0, 0.0, 0.0), ball=(0.2, 0.0), other=(-0.3, 0.0, 1.0)), False)
    assert math.isnan(hidden["y.ball.xc"]) and math.isnan(hidden["y.ball.yc"])
    aside = named(look((-1.0, 0.0, 0.0), ball=(0.2, 0.0), other=(-0.3, 0.5, 1.0)), False)
    assert aside["y.ball.xc"] == pytest.approx(free["y.ball.xc"])


def test_markers_front_and_rear_and_not_self_occluded():
    f = named(look((-1.0, 0.0, 0.0), other=(0.0, 0.0, math.pi / 2), with_agent=True), True)
    # the other robot faces +y (left in the image): its front marker is left of its rear one
    assert f["y.agent.m1x"] < f["y.agent.m2x"]
    assert f["y.agent.m1y"] == pytest.approx(f["y.agent.m2y"])
    f = named(look((-1.0, 0.0, math.pi), other=(0.0, 0.0, 0.0), with_agent=True), True)
    assert math.isnan(f["y.agent.m1x"]) and math.isnan(f["y.agent.m2y"])


def test_noise_is_half_a_pixel_per_feature():
    g = CameraGeometry.from_settings(Settings())
    n = 4000
    cam = (np.full(n, 0.2), np.zeros(n), np.ones(n), np.zeros(n))
    obs = observe(g, np.random.default_rng(1), cam, (np.full(n, 1.0), np.zeros(n)), None, False)
    assert np.isfinite(obs).all()
    assert obs.std(axis=0) == pytest.approx(np.full(12, 0.5), rel=0.06)

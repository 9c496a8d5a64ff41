"""Pinhole cameras: intrinsics, extrinsics, projection, serialisation."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from php_cli.sensors.camera import (
    CAMERA_NAMES,
    CameraConfig,
    CameraRig,
    ground_homography,
    pixel_rays,
    project,
)

RIG = CameraRig.default()


def test_default_rig_has_the_four_cameras():
    assert RIG.names == list(CAMERA_NAMES)
    assert [c.yaw for c in RIG] == [0.0, math.pi / 2, -math.pi / 2, math.pi]
    assert all(c.width == 224 and c.height == 224 and c.fov == 90.0 and c.z == 1.6 for c in RIG)


def test_intrinsics_by_hand():
    k = CameraConfig("front", width=224, height=224, fov=90.0).intrinsics()
    # tan(45 deg) = 1: the focal length is half the width.
    np.testing.assert_allclose(k, [[112.0, 0.0, 111.5], [0.0, 112.0, 111.5], [0.0, 0.0, 1.0]])
    k = CameraConfig("wide", width=320, height=160, fov=120.0).intrinsics()
    assert k[0, 0] == pytest.approx(160.0 / math.tan(math.radians(60.0)))
    assert k[1, 1] == k[0, 0] and (k[0, 2], k[1, 2]) == (159.5, 79.5)


@pytest.mark.parametrize("cam", RIG.cameras, ids=RIG.names)
def test_extrinsics_are_rigid(cam):
    e = cam.extrinsics()
    r = e[:3, :3]
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(r) == pytest.approx(1.0)
    # The camera centre maps to the camera-frame origin.
    np.testing.assert_allclose(e @ [cam.x, cam.y, cam.z, 1.0], [0, 0, 0, 1], atol=1e-12)


@pytest.mark.parametrize("cam", RIG.cameras, ids=RIG.names)
@pytest.mark.parametrize("pose", [(0.0, 0.0, 0.0), (12.0, -7.0, 0.9), (-40.0, 3.0, -2.5)])
def test_point_on_the_optical_axis_lands_on_the_principal_point(cam, pose):
    # Optical axis in the ego frame: yaw about z, tilted down by the pitch.
    axis = np.array(
        [math.cos(cam.pitch) * math.cos(cam.yaw), math.cos(cam.pitch) * math.sin(cam.yaw), -math.sin(cam.pitch)]
    )
    ego = np.array([cam.x, cam.y, cam.z]) + 10.0 * axis
    c, s = math.cos(pose[2]), math.sin(pose[2])
    world = np.array([pose[0] + c * ego[0] - s * ego[1], pose[1] + s * ego[0] + c * ego[1], ego[2]])
    uv, depth = project(world[None], np.array(pose), cam)
    np.testing.assert_allclose(uv[0], [111.5, 111.5], atol=1e-9)
    assert depth[0] == pytest.approx(10.0)


def test_front_camera_pixel_by_hand():
    cam = CameraConfig("front", x=1.0, z=1.6, pitch=0.0)
    # Ego at (100, 50) facing north: ego forward is world +y, ego left is world -x.
    pose = np.array([100.0, 50.0, math.pi / 2])
    # 10 m ahead of the camera, 2 m to the left, 0.5 m above it.
    world = np.array([[100.0 - 2.0, 50.0 + 1.0 + 10.0, 1.6 + 0.5]])
    uv, depth = project(world, pose, cam)
    # Camera frame: x right = -2, y down = -0.5, z forward = 10; u = cx + f x / z.
    np.testing.assert_allclose(uv[0], [111.5 + 112.0 * -2.0 / 10.0, 111.5 + 112.0 * -0.5 / 10.0])
    assert depth[0] == pytest.approx(10.0)


def test_side_cameras_look_sideways():
    pose = np.zeros(3)
    left, right = RIG["left"], RIG["right"]
    # A point level with the camera, straight out to the side, lands on the centre column
    # and, the camera tilting down, above the centre row by f tan(pitch).
    for cam, y in ((left, 12.0), (right, -12.0)):
        uv, depth = project(np.array([[cam.x, y, cam.z]]), pose, cam)
        assert uv[0, 0] == pytest.approx(111.5)
        assert uv[0, 1] == pytest.approx(111.5 - 112.0 * math.tan(cam.pitch))
        assert depth[0] == pytest.approx((abs(y) - abs(cam.y)) * math.cos(cam.pitch))
    # A point ahead of the ego is to the right in the left camera and to the left in the right one.
    uv_l, _ = project(np.array([[5.0, 6.0, 1.0]]), pose, left)
    uv_r, _ = project(np.array([[5.0, -6.0, 1.0]]), pose, right)
    assert uv_l[0, 0] > 111.5 > uv_r[0, 0]


@pytest.mark.parametrize("cam", RIG.cameras, ids=RIG.names)
def test_points_behind_a_camera_have_negative_depth_and_no_pixel(cam):
    behind = np.array([cam.x, cam.y, cam.z]) - 5.0 * np.array([math.cos(cam.yaw), math.sin(cam.yaw), 0.0])
    uv, depth = project(behind[None], np.zeros(3), cam)
    assert depth[0] < 0
    assert np.isnan(uv).all()


def test_rig_serialises_to_json_and_back():
    data = json.loads(json.dumps(RIG.to_dict()))
    back = CameraRig.from_dict(data)
    assert back == RIG
    for cam, d in zip(RIG, data["cameras"], strict=True):
        np.testing.assert_allclose(d["intrinsics"], cam.intrinsics())
        np.testing.assert_allclose(d["extrinsics"], cam.extrinsics())
    assert set(RIG.intrinsics()) == set(RIG.extrinsics()) == set(CAMERA_NAMES)


def test_rig_lookup_errors_name_the_cameras():
    with pytest.raises(KeyError, match="front"):
        RIG["roof"]


def test_cached_matrices_are_not_shared_mutable():
    cam = RIG["front"]
    k = cam.intrinsics()
    k[0, 0] = -1.0
    assert cam.intrinsics()[0, 0] == pytest.approx(112.0)


cameras = st.builds(
    CameraConfig,
    name=st.just("cam"),
    width=st.integers(16, 640),
    height=st.integers(16, 480),
    fov=st.floats(30.0, 150.0),
    x=st.floats(-3.0, 3.0),
    y=st.floats(-1.5, 1.5),
    z=st.floats(0.5, 3.0),
    yaw=st.floats(-math.pi, math.pi),
    pitch=st.floats(-0.3, 0.5),
)
poses = st.tuples(st.floats(-500, 500), st.floats(-500, 500), st.floats(-math.pi, math.pi)).map(np.array)


@settings(max_examples=60, deadline=None)
@given(cameras)
def test_config_round_trip(cam):
    assert CameraConfig.from_dict(json.loads(json.dumps(cam.to_dict()))) == cam


@settings(max_examples=60, deadline=None)
@given(cameras, poses, st.floats(-30, 30), st.floats(-30, 30))
def test_ground_homography_agrees_with_projection(cam, pose, gx, gy):
    world = np.array([[pose[0] + gx, pose[1] + gy, 0.0]])
    uv, depth = project(world, pose, cam)
    h = ground_homography(pose, cam) @ np.array([world[0, 0], world[0, 1], 1.0])
    assert h[2] == pytest.approx(depth[0], abs=1e-6)
    if depth[0] > 0.1:
        np.testing.assert_allclose(h[:2] / h[2], uv[0], rtol=1e-6, atol=1e-6)


def test_pixel_rays_go_through_their_pixels():
    cam = RIG["left"]
    rays = pixel_rays(cam)
    for v, u in ((0, 0), (111, 37), (223, 223)):
        point = np.array([cam.x, cam.y, cam.z]) + 7.0 * rays[v, u]
        uv, _ = project(point[None], np.zeros(3), cam)
        np.testing.assert_allclose(uv[0], [u, v], atol=1e-9)

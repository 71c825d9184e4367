"""Lidar and depth camera geometry against hand-computed values, and the gimbal's rate limit."""

from __future__ import annotations

import math

import cv2
import numpy as np

from sim.camera import CameraPose, DepthCamera, Gimbal
from sim.config import CameraConfig, GimbalConfig, LidarConfig
from sim.lidar import Lidar
from sim.world import WorldStart
from tests.sim.common import box_grid, make_world

BOX = (1.0, 9.0, 1.0, 7.0)  # free rectangle [m]


def box_ranges(x: float, y: float, angles: np.ndarray) -> np.ndarray:
    """Distance from (x, y) to the box's walls along each world angle."""
    c, s = np.cos(angles), np.sin(angles)
    with np.errstate(divide="ignore"):
        tx = np.where(c > 0, (BOX[1] - x) / c, (BOX[0] - x) / c)
        ty = np.where(s > 0, (BOX[3] - y) / s, (BOX[2] - y) / s)
    tx[np.abs(c) < 1e-12] = np.inf
    ty[np.abs(s) < 1e-12] = np.inf
    return np.minimum(tx, ty)


def test_lidar_ranges_in_a_box_match_geometry():
    lidar = Lidar(LidarConfig(), box_grid(*BOX))
    pose = (3.2, 2.7, 0.4)
    ranges = lidar.scan(pose, (50.0, 50.0, 0.2), None)  # person far off the map
    assert ranges.shape == (360,)
    expected = box_ranges(3.2, 2.7, -math.pi + 0.4 + np.arange(360) * 2 * math.pi / 360)
    np.testing.assert_allclose(ranges, expected, atol=0.02)


def test_lidar_person_occludes_and_noise_and_dropouts_are_bounded():
    lidar = Lidar(LidarConfig(), box_grid(*BOX))
    # Person 1.5 m straight behind the robot (beam 0 points at -pi in the body frame).
    ranges = lidar.scan((5.0, 4.0, 0.0), (3.5, 4.0, 0.225), None)
    assert abs(ranges[0] - (1.5 - 0.225)) < 1e-6
    assert ranges[180] > 3.9  # forward beam still sees the wall at x = 9
    rng = np.random.default_rng(0)
    noisy = np.array([lidar.scan((5.0, 4.0, 0.0), (3.5, 4.0, 0.225), rng) for _ in range(50)])
    dropped = noisy == 0.0
    assert 0.005 < dropped.mean() < 0.05  # about the configured 2 %
    err = (noisy - ranges)[~dropped]
    assert 0.005 < err.std() < 0.05


def test_person_renders_as_a_blob_at_the_expected_pixel_and_depth():
    cfg = CameraConfig()
    cam = DepthCamera(cfg, box_grid(0.2, 19.8, 0.2, 9.8, size=(20.0, 10.0)))
    pose = CameraPose(5.0, 5.0, 0.45, 0.0, 0.0)  # looking along +x, level
    px, py = 7.5, 5.0 + 0.6  # 2.5 m ahead, 0.6 m to the left
    depth = cam.render(pose, (px, py, 0.225, 1.7))
    blob = depth != cam.render(pose, (50.0, 50.0, 0.225, 1.7))  # what the person changes
    rows, cols = np.nonzero(blob)
    assert blob.sum() > 300
    u_expected = cam.cx - cam.fx * 0.6 / 2.5  # left in the world = smaller u
    assert abs(cols.mean() - u_expected) < 2.0
    v_floor = cam.cy + cam.fy * 0.45 / (2.5 - 0.225)  # the body's feet near the floor line
    assert abs(rows.max() - v_floor) < 3.0
    row = round(cam.cy)
    centre_col = round(u_expected)
    # Nearest point of the cylinder seen along that pixel's ray, z-depth.
    assert (
        abs(depth[row, centre_col] - (math.hypot(2.5, 0.6) - 0.225) * 2.5 / math.hypot(2.5, 0.6))
        < 0.02
    )
    # Floor below, at its analytic depth z = h / tan(angle below the axis).
    v = cfg.height - 1
    assert abs(depth[v, 5] - 0.45 * cam.fy / (v - cam.cy)) < 1e-3


def test_depth_is_16bit_millimetre_png_with_noise_growing_with_depth():
    cfg = CameraConfig()
    cam = DepthCamera(cfg, box_grid(*BOX))
    pose = CameraPose(2.0, 4.0, 0.45, 0.0, 0.0)  # facing the wall at x = 9, 7 m away
    clean = cam.render(pose, (50.0, 50.0, 0.225, 1.7))
    mm = cam.sense(clean, np.random.default_rng(1))
    decoded = cv2.imdecode(np.frombuffer(cam.encode_png(mm), np.uint8), cv2.IMREAD_UNCHANGED)
    assert decoded.dtype == np.uint16 and decoded.shape == (cfg.height, cfg.width)
    np.testing.assert_array_equal(decoded, mm)
    # Rows just above the horizon see the 2 m wall (higher rows look over it: no return).
    wall = slice(round(cam.cy - cam.fy * (2.0 - 0.45) / 7.0) + 2, round(cam.cy) - 5)
    centre = slice(120, 200)  # columns that see the far wall, not the side walls
    assert (clean[: wall.start - 4, centre] == 0).all()
    got, ref = decoded[wall, centre], clean[wall, centre]
    err = (got.astype(float) * 1e-3 - ref)[got > 0]
    assert abs(np.median(ref) - 7.0) < 0.2
    assert 0.5 * 0.002 * 49 < err.std() < 2 * 0.002 * 49  # std ~ 0.002 z^2
    near = decoded[-1] * 1e-3 - clean[-1]  # bottom row sees the floor ~0.6 m away
    assert np.abs(near[decoded[-1] > 0]).std() < 0.01


def test_gimbal_slews_at_its_rate_limit():
    g = Gimbal(GimbalConfig())
    g.command(0.0, 0.5)
    for _ in range(50):  # 0.1 s
        g.step(0.002)
    assert abs(g.pan - (math.pi - 0.4)) < 1e-9  # 4 rad/s
    assert abs(g.tilt - 0.45) < 1e-9  # 3 rad/s from 0.15, reached 0.45 ...
    for _ in range(500):
        g.step(0.002)
    assert (g.pan, g.tilt) == (0.0, 0.5)
    g.command(10.0, -3.0)
    assert g.target == (3.6, -0.5)  # clipped to the gimbal's range


def test_world_camera_follows_robot_and_gimbal():
    w = make_world(WorldStart(5.0, 5.0, 0.5, 5.0 - 1.2 * math.cos(0.5), 5.0 - 1.2 * math.sin(0.5)))
    pose = w.camera_pose()
    assert abs(pose.yaw - (0.5 + math.pi)) < 1e-12  # home pan looks back at the person
    assert abs(pose.x - (5.0 - 0.1 * math.cos(0.5))) < 1e-12
    mm, _ = w.depth_image()
    assert mm.dtype == np.uint16
    assert (mm[:, 140:180] > 0).any() and mm[100:140, 150:170].min() < 1500  # person ~1 m

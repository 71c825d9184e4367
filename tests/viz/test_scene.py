"""The geometry every view of a run draws, against hand-computed cases."""

from __future__ import annotations

import math

import numpy as np

from domain.model import SLACK, TAUT
from lcmtypes.human_state_lcmt import human_state_lcmt
from lcmtypes.hybrid_state_lcmt import hybrid_state_lcmt
from lcmtypes.lidar_scan_lcmt import lidar_scan_lcmt
from viz import scene


def test_the_person_is_behind_the_robot_along_the_leash():
    msg = hybrid_state_lcmt()
    msg.x, msg.y, msg.theta, msg.phi, msg.l, msg.mode = 2.0, 1.0, math.pi / 2, 0.0, 1.2, TAUT
    pair = scene.pair_from_hybrid(msg)
    assert np.allclose(pair.person, (2.0, -0.2))
    assert scene.leash_colour(pair.mode) == scene.LEASH_TAUT
    assert scene.leash_colour(SLACK) == scene.LEASH_SLACK


def test_scan_points_land_in_the_map_frame_and_no_returns_are_dropped():
    scan = lidar_scan_lcmt()
    scan.angle_min, scan.angle_increment = 0.0, math.pi / 2
    scan.range_min, scan.range_max = 0.1, 10.0
    scan.ranges = [1.0, 0.0, 2.0, 3.0]  # 0 = no return
    scan.num_ranges = 4
    pts = scene.scan_in_map(scan, (1.0, 2.0, math.pi / 2))
    assert np.allclose(pts, [(1.0, 3.0), (1.0, 0.0), (4.0, 2.0)], atol=1e-12)


def test_covariance_ellipse_axes_are_two_sigma_along_the_principal_directions():
    a, b, angle = scene.covariance_ellipse(np.diag([0.04, 0.01]))
    assert math.isclose(a, 0.4) and math.isclose(b, 0.2)
    assert math.isclose(abs(math.cos(angle)), 1.0)
    msg = human_state_lcmt()
    c, s = math.cos(0.3), math.sin(0.3)
    rot = np.array([[c, -s], [s, c]])
    cov = np.zeros((4, 4))
    cov[:2, :2] = rot @ np.diag([0.09, 0.01]) @ rot.T
    msg.cov = list(cov.ravel())
    a, b, angle = scene.covariance_ellipse(scene.track_position_cov(msg))
    assert math.isclose(a, 0.6) and math.isclose(b, 0.2)
    assert math.isclose(math.tan(angle), math.tan(0.3))
    outline = scene.ellipse_outline((1.0, 1.0), a, b, angle)
    d = outline - (1.0, 1.0)
    along = d @ rot
    assert np.allclose((along[:, 0] / a) ** 2 + (along[:, 1] / b) ** 2, 1.0)

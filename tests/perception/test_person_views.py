"""Person detection from the guide's own viewpoint (issue 14): the camera 0.4-0.45 m above the
floor sees a person 0.4-1.5 m away among doors and cabinets, cut by the image's edges; flat
panels of person size are not people; the real Kinect frames cropped at each edge still give
the same people."""

from __future__ import annotations

import dataclasses
import math

import cv2
import numpy as np
import pytest

from domain.occupancy_map import OccupancyGrid
from domain.se2 import transform_points
from perception.person_detection import (
    CUT_BOTTOM,
    CUT_LEFT,
    CUT_RIGHT,
    CUT_TOP,
    CameraIntrinsics,
    FloorFrame,
    PersonDetector,
    cut_edges,
    fit_floor,
    mapped_wall_distance,
)
from sim.camera import DepthCamera, Panel, box_panels
from sim.config import CameraConfig
from tests.conftest import SCENARIOS, SHARED_DATA

RGBD = SHARED_DATA / "rgbd"
FIVE = RGBD / "five_people_depth_mm.png"
NONE = RGBD / "no_person_depth_mm.png"
FIVE_FLOOR = (-0.0103586, 0.997011, 0.0765573, -1.26614)  # from the data README
needs_data = pytest.mark.skipif(not FIVE.exists(), reason="shared real data not present")

GIMBAL = CameraConfig()  # the D435 on the gimbal, 0.45 m up
KINECT_LOW = CameraConfig(hfov_deg=57.0, mount_z=0.40)  # a Kinect-like camera, 0.40 m up
ROBOT = (4.0, 4.7, 0.0)  # paper_doorway's first room; the person behind, along -x
RADIUS = 0.225  # the sim's person cylinder [m]
FLAT_OFF = dataclasses.replace(
    PersonDetector().config, min_plane_width=math.inf, min_corner_face=math.inf
)


@pytest.fixture(scope="module")
def grid():
    return OccupancyGrid.load(SCENARIOS / "paper_doorway" / "map.yaml")


def _view(grid, cfg, person, panels, *, aimed: bool, pan_offset: float = 0.0, seed: int = 0):
    """The frame (PNG), intrinsics, floor frame and wall filter of the camera on ROBOT looking
    at `person` (x, y), aimed at the torso or level."""
    cam = DepthCamera(cfg, grid, tuple(panels))
    optical = cam.pose(ROBOT, 0.0, 0.0)
    dx, dy = person[0] - optical.x, person[1] - optical.y
    pan = math.atan2(dy, dx) - ROBOT[2] + pan_offset
    tilt = max(math.atan2(cfg.mount_z - 0.9, math.hypot(dx, dy)), -0.5) if aimed else 0.0
    depth = cam.render(cam.pose(ROBOT, pan, tilt), (person[0], person[1], RADIUS, 1.7))
    png = DepthCamera.encode_png(cam.sense(depth, np.random.default_rng(seed)))
    intr = CameraIntrinsics(cfg.width, cfg.height, cam.fx, cam.fy, cam.cx, cam.cy, 0.001)
    floor = FloorFrame.from_gimbal(pan, tilt, (cfg.mount_x, cfg.mount_y, cfg.mount_z))

    return png, intr, floor, mapped_wall_distance(grid, ROBOT)


def _behind(surface_range: float, cfg: CameraConfig, side: float = 0.0) -> tuple[float, float]:
    """A person whose surface is `surface_range` from the optical centre, behind the robot."""
    x0 = ROBOT[0] + cfg.mount_x
    return (x0 - surface_range - RADIUS, ROBOT[1] + side)


def _furniture(person: tuple[float, float]) -> list[Panel]:
    """A door leaf on the person's left and a cabinet at an angle on their right."""
    px, py = person
    door = box_panels(px - 0.3, py + 0.85, 0.9, 0.04, 0.3, 2.0)
    cabinet = box_panels(px + 0.1, py - 0.95, 0.8, 0.45, -0.6, 1.4)
    return [*door, *cabinet]


@pytest.mark.parametrize("surface_range", [0.4, 0.8, 1.5])
@pytest.mark.parametrize(
    ("cfg", "aimed"), [(GIMBAL, True), (KINECT_LOW, False)], ids=["gimbal", "low"]
)
def test_the_person_is_found_among_furniture_from_the_robot(grid, cfg, aimed, surface_range):
    person = _behind(surface_range, cfg)
    png, intr, floor, walls = _view(grid, cfg, person, _furniture(person), aimed=aimed)
    result = PersonDetector().detect(png, intr, floor, walls)
    assert result.ok and len(result.detections) == 1, result
    d = result.detections[0]
    w = transform_points(ROBOT, np.array([[d.x, d.y]]))[0]
    assert math.hypot(w[0] - person[0], w[1] - person[1]) < 0.15
    if not aimed and surface_range <= 0.8:
        assert d.cut & CUT_TOP, cut_edges(d.cut)  # legs and hips only, cut by the top
    if surface_range >= 0.8:  # (nearer, the person fills the view)
        # Without the flat-surface test the panels would be people too.
        naive = PersonDetector(FLAT_OFF).detect(png, intr, floor, walls)
        assert len(naive.detections) > 1 and result.planar >= 1


def test_close_people_are_cut_by_the_edges_they_touch(grid):
    person = _behind(0.4, GIMBAL)
    png, intr, floor, walls = _view(grid, GIMBAL, person, [], aimed=True)
    (d,) = PersonDetector().detect(png, intr, floor, walls).detections
    assert d.cut & CUT_BOTTOM  # the camera looks up at the torso: the feet are below the view
    for offset, edge in ((0.75, CUT_RIGHT), (-0.75, CUT_LEFT)):  # the gimbal lags by 43 deg
        png, intr, floor, walls = _view(grid, GIMBAL, person, [], aimed=True, pan_offset=offset)
        (d,) = PersonDetector().detect(png, intr, floor, walls).detections
        assert d.cut & edge, cut_edges(d.cut)
        w = transform_points(ROBOT, np.array([[d.x, d.y]]))[0]
        assert math.hypot(w[0] - person[0], w[1] - person[1]) < 0.25


@pytest.mark.parametrize(
    "panels",
    [
        box_panels(2.7, 4.7, 0.8, 0.04, math.pi / 2, 2.0),  # a door leaf facing the camera
        box_panels(2.7, 4.7, 0.9, 0.04, math.pi / 2 + 0.7, 2.0),  # ... turned 40 deg
        box_panels(2.8, 4.6, 0.6, 0.45, 0.5, 1.2),  # a cabinet, two faces in view
        box_panels(2.7, 4.8, 0.6, 0.04, math.pi / 2, 1.7),  # a partition of person size
    ],
    ids=["door", "door-turned", "cabinet", "partition"],
)
@pytest.mark.parametrize(
    ("cfg", "aimed"), [(GIMBAL, True), (KINECT_LOW, False)], ids=["gimbal", "low"]
)
def test_a_flat_panel_of_person_size_is_nobody(grid, panels, cfg, aimed):
    far = (50.0, 50.0)  # nobody in view
    cam = DepthCamera(cfg, grid, panels)
    tilt = -0.3 if aimed else 0.0
    depth = cam.render(cam.pose(ROBOT, math.pi, tilt), (*far, RADIUS, 1.7))
    png = DepthCamera.encode_png(cam.sense(depth, np.random.default_rng(5)))
    intr = CameraIntrinsics(cfg.width, cfg.height, cam.fx, cam.fy, cam.cx, cam.cy, 0.001)
    floor = FloorFrame.from_gimbal(math.pi, tilt, (cfg.mount_x, cfg.mount_y, cfg.mount_z))
    result = PersonDetector().detect(png, intr, floor)
    assert result.ok and result.detections == [] and result.planar >= 1, result
    assert PersonDetector(FLAT_OFF).detect(png, intr, floor).detections  # person-sized indeed


# --- the real frames, cropped ------------------------------------------------------------------
def _crop(depth, intr: CameraIntrinsics, rows: tuple[int, int], cols: tuple[int, int]):
    (v0, v1), (u0, u1) = rows, cols
    part = np.ascontiguousarray(depth[v0:v1, u0:u1])
    k = CameraIntrinsics(u1 - u0, v1 - v0, intr.fx, intr.fy, intr.cx - u0, intr.cy - v0)
    return part, k


# Rows and columns kept: each crop cuts every person (top, bottom) or one through the middle.
CROPS = {
    "top": ((190, 480), (0, 640), CUT_TOP),
    "bottom": ((0, 380), (0, 640), CUT_BOTTOM),
    "left": ((0, 480), (88, 640), CUT_LEFT),
    "right": ((0, 480), (0, 527), CUT_RIGHT),
}


@needs_data
@pytest.mark.parametrize("edge", list(CROPS))
def test_the_five_people_cropped_at_an_edge_are_the_same_five(edge):
    depth = cv2.imread(str(FIVE), cv2.IMREAD_UNCHANGED)
    intr = CameraIntrinsics(640, 480, 525.0, 525.0, 319.5, 239.5)
    floor = FloorFrame.from_plane(*FIVE_FLOOR)
    whole = PersonDetector().detect(depth, intr, floor).detections
    assert len(whole) == 5
    rows, cols, bit = CROPS[edge]
    part, k = _crop(depth, intr, rows, cols)
    found = PersonDetector().detect(part, k, floor).detections
    assert len(found) == 5
    # One to one with the uncropped people, in the camera's floor plane (x, z).
    ref = np.array([[d.camera_xyz[0], d.camera_xyz[2]] for d in whole])
    got = np.array([[d.camera_xyz[0], d.camera_xyz[2]] for d in found])
    dist = np.hypot(ref[:, None, 0] - got[None, :, 0], ref[:, None, 1] - got[None, :, 1])
    match = dist.argmin(axis=1)
    assert sorted(match) == list(range(5)) and dist.min(axis=1).max() < 0.35
    cut = [d for d in found if d.cut & bit]
    assert len(cut) == (5 if edge in ("top", "bottom") else 1), [cut_edges(d.cut) for d in found]


@needs_data
@pytest.mark.parametrize("edge", list(CROPS))
def test_the_empty_frame_cropped_at_an_edge_is_still_empty(edge):
    depth = cv2.imread(str(NONE), cv2.IMREAD_UNCHANGED)
    intr = CameraIntrinsics(640, 480, 525.0, 525.0, 320.0, 240.0)
    floor = fit_floor(depth, intr)
    assert floor is not None
    rows, cols, _ = CROPS[edge]
    part, k = _crop(depth, intr, rows, cols)
    assert PersonDetector().detect(part, k, floor).detections == []

"""Person detection: real Kinect frames (../shared/data/real/rgbd, read in place), frames
rendered by the sim's depth camera, bad frames, the frame conventions and the CLI."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import cv2
import numpy as np
import pytest

from domain.occupancy_map import OccupancyGrid
from domain.se2 import transform_points
from perception.person_detection import (
    STATUS_OK,
    CameraIntrinsics,
    FloorFrame,
    PersonDetector,
    fit_floor,
    mapped_wall_distance,
)
from sim.camera import DepthCamera
from sim.config import CameraConfig
from tests.conftest import ROOT, SCENARIOS, SHARED_DATA

RGBD = SHARED_DATA / "rgbd"
FIVE = RGBD / "five_people_depth_mm.png"
NONE = RGBD / "no_person_depth_mm.png"
# From the data README: Kinect v1 intrinsics and the five-people frame's floor plane.
KINECT = CameraIntrinsics(640, 480, 525.0, 525.0, 319.5, 239.5)
KINECT_NO_PERSON = CameraIntrinsics(640, 480, 525.0, 525.0, 320.0, 240.0)
FIVE_FLOOR = (-0.0103586, 0.997011, 0.0765573, -1.26614)

needs_data = pytest.mark.skipif(not FIVE.exists(), reason="shared real data not present")


def _read(path):
    return cv2.imread(str(path), cv2.IMREAD_UNCHANGED)


@needs_data
def test_five_people_frame_gives_exactly_five_people():
    result = PersonDetector().detect(_read(FIVE), KINECT, FloorFrame.from_plane(*FIVE_FLOOR))
    assert result.status == STATUS_OK
    assert len(result.detections) == 5
    for d in result.detections:
        assert 1.3 <= d.height <= 2.3  # the README's range of the five people's heights
        assert 1.5 < d.camera_xyz[2] < 4.0  # all walk within a few metres of the camera
    xs = sorted(d.camera_xyz[0] for d in result.detections)
    assert min(np.diff(xs)) > 0.25  # five distinct people, not one split in two


@needs_data
def test_five_people_with_a_fitted_floor():
    frame = _read(FIVE)
    floor = fit_floor(frame, KINECT)
    assert floor is not None
    up = floor.rotation[2]  # the floor normal in the camera frame
    assert abs(up @ np.array([0.0, -1.0, 0.0])) > 0.99
    assert floor.translation[2] == pytest.approx(1.266, abs=0.15)
    assert len(PersonDetector().detect(frame, KINECT, floor).detections) == 5


@needs_data
def test_no_person_frame_gives_nobody():
    frame = _read(NONE)
    floor = fit_floor(frame, KINECT_NO_PERSON)  # the README gives no plane for this frame
    assert floor is not None
    result = PersonDetector().detect(frame, KINECT_NO_PERSON, floor)
    assert result.status == STATUS_OK
    assert result.detections == []


@pytest.mark.parametrize(
    ("frame", "status"),
    [
        (np.zeros((240, 320), np.uint16), "frame size"),
        (np.zeros((480, 640), np.uint16), "no valid depth"),
        (np.full((480, 640), np.nan, np.float32), "non-finite"),
        (np.where(np.eye(480, 640) > 0, np.nan, 2.0).astype(np.float32), "non-finite"),
        (b"\x89PNG\r\n\x1a\n garbage", "undecodable"),
        (b"", "undecodable"),
        (np.zeros((480, 640, 3), np.uint16), "2-D"),
    ],
)
def test_bad_frames_give_an_empty_result_with_a_reason(frame, status):
    result = PersonDetector().detect(frame, KINECT, FloorFrame.level(1.2))
    assert result.detections == []
    assert not result.ok and status in result.status


def test_gimbal_floor_frame_follows_the_message_convention():
    mount = (-0.1, 0.0, 0.45)
    straight = FloorFrame.from_gimbal(0.0, 0.0, mount)
    assert straight.rotation @ [0, 0, 1] == pytest.approx([1, 0, 0])  # camera z -> body x
    assert straight.rotation @ [1, 0, 0] == pytest.approx([0, -1, 0])  # camera x -> -body y
    down = FloorFrame.from_gimbal(0.0, 0.3, mount)
    assert (down.rotation @ [0, 0, 1])[2] == pytest.approx(-math.sin(0.3))  # tilt > 0: down
    back = FloorFrame.from_gimbal(math.pi, 0.0, mount)
    p = back.rotation @ [0, 0, 2.0] + back.translation
    assert p == pytest.approx([-2.1, 0.0, 0.45], abs=1e-9)
    assert back.to_camera(p) == pytest.approx([0, 0, 2.0], abs=1e-9)


# --- the sim's rendered frames ----------------------------------------------------------------
CASES = [  # robot pose (x, y, theta), person (x, y) in paper_doorway
    ((4.0, 4.7, 0.0), (2.8, 4.7)),  # start: straight behind
    ((8.0, 4.7, 0.0), (6.8, 4.9)),  # in the first doorway
    ((12.0, 4.7, 0.0), (10.9, 4.3)),  # corridor, off-centre
    ((14.3, 6.4, 1.57), (14.3, 5.2)),  # turning into the side door
    ((14.3, 7.6, 1.57), (14.0, 6.5)),  # the person in the narrow passage, near its wall
    ((6.0, 3.0, 0.5), (5.0, 2.4)),  # oblique in the room
]


@pytest.fixture(scope="module")
def sim_camera():
    grid = OccupancyGrid.load(SCENARIOS / "paper_doorway" / "map.yaml")
    cfg = CameraConfig()
    return grid, cfg, DepthCamera(cfg, grid)


def _render(sim_camera, robot, person, seed):
    _, cfg, cam = sim_camera
    c, s = math.cos(robot[2]), math.sin(robot[2])
    dx, dy = person[0] - robot[0], person[1] - robot[1]
    bx, by = c * dx + s * dy - cfg.mount_x, -s * dx + c * dy - cfg.mount_y
    pan, tilt = math.atan2(by, bx), math.atan2(cfg.mount_z - 0.9, math.hypot(bx, by))
    depth = cam.render(cam.pose(robot, pan, tilt), (person[0], person[1], 0.225, 1.7))
    png = DepthCamera.encode_png(cam.sense(depth, np.random.default_rng(seed)))
    intr = CameraIntrinsics(cfg.width, cfg.height, cam.fx, cam.fy, cam.cx, cam.cy, 0.001)
    floor = FloorFrame.from_gimbal(pan, tilt, (cfg.mount_x, cfg.mount_y, cfg.mount_z))
    return png, intr, floor


@pytest.mark.parametrize(("robot", "person"), CASES)
def test_sim_frames_give_the_person_where_it_is(sim_camera, robot, person):
    grid = sim_camera[0]
    png, intr, floor = _render(sim_camera, robot, person, seed=1)

    result = PersonDetector().detect(png, intr, floor, mapped_wall_distance(grid, robot))
    assert result.ok and len(result.detections) == 1
    d = result.detections[0]
    world = transform_points(robot, np.array([[d.x, d.y]]))[0]
    assert math.hypot(world[0] - person[0], world[1] - person[1]) < 0.1
    assert d.height == pytest.approx(1.7, abs=0.1)


# paper_doorway's side door, the person pulled past its left jamb (13.8, 5.6) while the robot,
# in the door, looks back at them (states of a lockstep run that ended on that jamb).
JAMB_CASES = [
    ((14.43, 6.31), (13.74, 5.25)),
    ((14.43, 6.37), (13.74, 5.29)),
    ((14.41, 6.40), (13.76, 5.32)),
]


@pytest.mark.parametrize(("robot_xy", "person"), JAMB_CASES)
def test_a_person_beside_a_jamb_is_not_placed_away_from_it(sim_camera, robot_xy, person):
    # The points within map_clearance of the jamb are the person's own side: dropping them put
    # the person 0.10-0.13 m away from the jamb, which the planner then took to be clear.
    robot = (*robot_xy, math.atan2(robot_xy[1] - person[1], robot_xy[0] - person[0]))
    grid = sim_camera[0]
    png, intr, floor = _render(sim_camera, robot, person, seed=0)
    result = PersonDetector().detect(png, intr, floor, mapped_wall_distance(grid, robot))
    assert len(result.detections) == 1
    d = result.detections[0]
    world = transform_points(robot, np.array([[d.x, d.y]]))[0]
    assert math.hypot(world[0] - person[0], world[1] - person[1]) < 0.06


# Not the narrow-passage case: a person 0.3 m from a wall merges with it on the floor grid, and a
# stub of that wall is then taken for a second person; the node removes mapped walls first.
@pytest.mark.parametrize(("robot", "person"), CASES[:4] + CASES[5:])
def test_sim_walls_are_not_people_even_without_the_map(sim_camera, robot, person):
    png, intr, floor = _render(sim_camera, robot, person, seed=2)
    result = PersonDetector().detect(png, intr, floor)
    assert len(result.detections) == 1


def test_empty_scene_gives_nobody(sim_camera):
    _, cfg, cam = sim_camera
    depth = cam.render(cam.pose((4.0, 4.7, 0.0), math.pi, 0.1), (50.0, 50.0, 0.225, 1.7))
    png = DepthCamera.encode_png(cam.sense(depth, np.random.default_rng(3)))
    intr = CameraIntrinsics(cfg.width, cfg.height, cam.fx, cam.fy, cam.cx, cam.cy, 0.001)
    floor = FloorFrame.from_gimbal(math.pi, 0.1, (cfg.mount_x, cfg.mount_y, cfg.mount_z))
    assert PersonDetector().detect(png, intr, floor).detections == []


# --- the command --------------------------------------------------------------------------
def _cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "apps.detect_people", *map(str, args)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )


@needs_data
def test_cli_prints_five_people_as_json():
    floor = ["--floor", *FIVE_FLOOR]
    out = _cli(FIVE, "--fx", 525, "--fy", 525, "--cx", 319.5, "--cy", 239.5, *floor)
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    assert doc["count"] == 5 and len(doc["people"]) == 5
    assert all(len(p["position_camera"]) == 3 and p["height"] > 1.3 for p in doc["people"])
    # One of the five stands beside a nearer one, partly hidden.
    assert sum(p["cut"] == ["occluded"] for p in doc["people"]) == 1


@needs_data
def test_cli_with_a_camera_height_or_a_fitted_floor():
    intr = ["--fx", 525, "--fy", 525, "--cx", 319.5, "--cy", 239.5]
    out = _cli(FIVE, *intr)  # no floor given: RANSAC fit
    assert out.returncode == 0 and json.loads(out.stdout)["count"] == 5
    out = _cli(FIVE, *intr, "--camera-height", 1.27)  # assumes a level camera (it is not)
    assert out.returncode == 0 and json.loads(out.stdout)["count"] >= 1
    out = _cli(FIVE, *intr, "--camera-height", -1)
    assert out.returncode == 2 and "camera-height" in out.stderr


@needs_data
def test_cli_bad_input_is_one_line_and_exit_2(tmp_path):
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"not a png")
    intr = ["--fx", 525, "--fy", 525, "--cx", 319.5, "--cy", 239.5]
    for args in ([bad, *intr], [tmp_path / "missing.png", *intr], [FIVE, "--fx", 525]):
        out = _cli(*args)
        assert out.returncode == 2
        assert "Traceback" not in out.stderr and out.stderr.strip()
    out = _cli(bad, *intr)
    assert len(out.stderr.strip().splitlines()) == 1


def test_random_garbage_never_raises():
    rng = np.random.default_rng(7)
    det = PersonDetector()
    cam = CameraIntrinsics(320, 240, 190.0, 190.0, 159.5, 119.5)
    floor = FloorFrame.from_gimbal(math.pi, 0.1, (-0.1, 0.0, 0.45))
    frames = [
        rng.integers(0, 65535, (240, 320), dtype=np.uint16),  # noise over the whole range
        rng.integers(0, 3000, (240, 320), dtype=np.uint16),
        rng.normal(2000, 3000, (240, 320)).astype(np.float32),  # negative depths too
        np.full((240, 320), np.inf, np.float32),
        np.ones((240, 320), dtype=bool),
        rng.bytes(5000),
        DepthCamera.encode_png(rng.integers(0, 65535, (240, 320), dtype=np.uint16)),
    ]
    for frame in frames:
        result = det.detect(frame, cam, floor)
        assert isinstance(result.detections, list)
        assert all(math.isfinite(d.x) and math.isfinite(d.y) for d in result.detections)

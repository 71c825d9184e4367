"""The depth-camera driver on the real Kinect frames of ../shared/data/real/rgbd read as a
folder: the published frames hold the files' depth values, the calibration's intrinsics and
the gimbal's angles, and the perception node finds the five people in them (and nobody in the
empty frame). Plus the calibration readers and the one-line start-up errors."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import cv2
import numpy as np
import pytest

from domain.scenario import Scenario
from drivers import DeviceError
from drivers.calibration import load_intrinsics
from drivers.camera import CameraNode
from drivers.config import CameraConfig
from lcmtypes.depth_image_lcmt import depth_image_lcmt
from lcmtypes.gimbal_state_lcmt import gimbal_state_lcmt
from lcmtypes.process_status_lcmt import process_status_lcmt
from perception.node import PerceptionNode
from runtime.lockstep import LockstepRuntime
from runtime.node import Node
from tests.conftest import ROOT, SCENARIOS, SHARED_DATA

RGBD = SHARED_DATA / "rgbd"
XML = RGBD / "no_person_intrinsics.xml"
needs_data = pytest.mark.skipif(not XML.exists(), reason="shared real data not present")
# The five-people frame's floor plane (data README): the camera 1.266 m up, looking
# asin(0.0766) = 0.0767 rad down.
MOUNT_Z, TILT = 1.266, math.asin(0.0765573)


@needs_data
def test_openni_xml_and_opencv_yaml_calibrations(tmp_path):
    k = load_intrinsics(XML)
    assert (k.fx, k.fy, k.cx, k.cy, k.depth_scale) == (525.0, 525.0, 320.0, 240.0, 0.001)
    yaml_path = tmp_path / "calib.yaml"
    fs = cv2.FileStorage(str(yaml_path), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", 640)
    fs.write("image_height", 480)
    fs.write("camera_matrix", np.array([[580.5, 0, 314.2], [0, 579.0, 243.9], [0, 0, 1.0]]))
    fs.release()
    k = load_intrinsics(yaml_path)
    assert (k.fx, k.fy, k.cx, k.cy, k.width, k.height) == (580.5, 579.0, 314.2, 243.9, 640, 480)
    bad = tmp_path / "bad.yaml"
    bad.write_text("%YAML:1.0\nfocal: 3\n")
    with pytest.raises(ValueError, match="camera_matrix"):
        load_intrinsics(bad)


class GimbalStub(Node):
    """The gimbal driver, as far as the camera can tell: it holds pan 0, tilt TILT."""

    def __init__(self) -> None:
        super().__init__("gimbal_leash")
        self.every(50.0, self.publish_state)

    def publish_state(self) -> None:
        msg = gimbal_state_lcmt()
        msg.utime = self.now_utime()
        msg.pan, msg.tilt, msg.valid = 0.0, TILT, True
        self.publish("gimbal_state", msg)


@needs_data
def test_folder_replay_carries_depth_intrinsics_and_gimbal_and_perception_finds_five_people():
    cfg = CameraConfig(str(RGBD), str(XML), mount_x=0.0, mount_z=MOUNT_Z)
    camera = CameraNode.from_config(cfg)
    scenario = Scenario.load(SCENARIOS / "open_room")  # the robot at (2.5, 4) in a 10x8 m room
    perception = PerceptionNode.from_scenario(scenario, seed=0)
    rt = LockstepRuntime([GimbalStub(), camera, perception], start_utime=1_000_000)
    frames: list[depth_image_lcmt] = []
    found: list[int] = []
    rt.listen("depth_image", lambda c, d: frames.append(depth_image_lcmt.decode(d)))

    def on_status(channel: str, data: bytes) -> None:
        found.append(json.loads(process_status_lcmt.decode(data).detail)["detections"])

    rt.listen("status_perception", on_status)
    rt.run_for(0.99)  # 15 frames at 15 Hz: five_people, no_person, five_people, ...
    rt.stop()
    files = [RGBD / "five_people_depth_mm.png", RGBD / "no_person_depth_mm.png"]
    assert [p.name for p in camera.source.skipped] == ["five_people_rgb.png", "no_person_rgb.png"]
    assert len(frames) == 15
    for i, msg in enumerate(frames):
        expected = cv2.imread(str(files[i % 2]), cv2.IMREAD_UNCHANGED)
        depth = cv2.imdecode(np.frombuffer(bytes(msg.png), np.uint8), cv2.IMREAD_UNCHANGED)
        assert depth.dtype == np.uint16 and np.array_equal(depth, expected)  # the same values
        assert (msg.width, msg.height) == (640, 480) and msg.valid
        assert (msg.fx, msg.fy, msg.cx, msg.cy, msg.depth_scale) == pytest.approx(
            (525.0, 525.0, 320.0, 240.0, 0.001)
        )
        assert (msg.pan, msg.tilt) == pytest.approx((0.0, TILT))
        assert msg.mount_z == pytest.approx(MOUNT_Z)
    # Perception's own count of detections: 5 per five-people frame, none in the empty room.
    assert perception.counts["frames"] == 15 and perception.counts["bad_frames"] == 0
    assert perception.counts["detections"] == 5 * 8
    assert found[-1] == 5 * 8  # and its last heartbeat says so


@needs_data
def test_a_16_bit_video_replays_the_same_depth(tmp_path):
    frames = [cv2.imread(str(RGBD / f), cv2.IMREAD_UNCHANGED) for f in
              ("five_people_depth_mm.png", "no_person_depth_mm.png")]  # fmt: skip
    video = tmp_path / "depth.mkv"
    params = [cv2.VIDEOWRITER_PROP_DEPTH, cv2.CV_16U, cv2.VIDEOWRITER_PROP_IS_COLOR, 0]
    fourcc = cv2.VideoWriter_fourcc(*"FFV1")
    writer = cv2.VideoWriter(str(video), cv2.CAP_FFMPEG, fourcc, 15.0, (640, 480), params)
    for f in frames:
        writer.write(f)
    writer.release()
    camera = CameraNode.from_config(CameraConfig(str(video), str(XML), use_gimbal=False))
    rt = LockstepRuntime([camera])
    got: list[depth_image_lcmt] = []
    rt.listen("depth_image", lambda c, d: got.append(depth_image_lcmt.decode(d)))
    rt.run_for(0.3)  # 5 frames: the video twice and a half (it loops)
    assert len(got) == 5 and all(m.valid for m in got)
    for i, msg in enumerate(got):
        depth = cv2.imdecode(np.frombuffer(bytes(msg.png), np.uint8), cv2.IMREAD_UNCHANGED)
        assert np.array_equal(depth, frames[i % 2])
        assert (msg.pan, msg.tilt) == pytest.approx((camera.cfg.pan, camera.cfg.tilt))  # fixed


@needs_data
def test_frames_without_a_recent_gimbal_state_are_invalid():
    camera = CameraNode.from_config(CameraConfig(str(RGBD), str(XML)))
    rt = LockstepRuntime([camera])
    frames: list[depth_image_lcmt] = []
    rt.listen("depth_image", lambda c, d: frames.append(depth_image_lcmt.decode(d)))
    rt.run_for(0.5)
    assert frames and not any(m.valid for m in frames)
    assert "camera direction unknown" in camera.last_error


def test_a_missing_calibration_is_a_one_line_error(tmp_path):
    with pytest.raises(DeviceError, match=r"camera: .*nope.xml: cannot read"):
        CameraNode.from_config(CameraConfig(str(tmp_path), str(tmp_path / "nope.xml")))


@needs_data  # a readable calibration, so that the missing camera is what the error names
def test_a_missing_camera_is_a_one_line_error(tmp_path):
    cmd = [sys.executable, "-m", "apps.camera", "--source", str(tmp_path / "video0"),
           "--intrinsics", str(XML)]  # fmt: skip
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert done.stderr.strip() == f"error: camera {tmp_path / 'video0'}: no such device or file"

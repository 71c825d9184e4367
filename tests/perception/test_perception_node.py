"""The perception node in lockstep with a synthetic world: a robot walking along the room of
paper_doorway with the person a taut leash behind it. The world publishes exact odometry, lidar
scans ray-cast on the map, depth frames rendered by the sim's camera model at the commanded
gimbal angles, and the tension; the node's hybrid_state must match the truth, and garbage must
be survived, counted and turn the output invalid rather than wrong."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from domain.model import SLACK, TAUT
from domain.occupancy_map import OccupancyGrid
from domain.scenario import Scenario
from lcmtypes.depth_image_lcmt import depth_image_lcmt
from lcmtypes.gimbal_command_lcmt import gimbal_command_lcmt
from lcmtypes.gimbal_state_lcmt import gimbal_state_lcmt
from lcmtypes.human_state_lcmt import human_state_lcmt
from lcmtypes.hybrid_state_lcmt import hybrid_state_lcmt
from lcmtypes.leash_tension_lcmt import leash_tension_lcmt
from lcmtypes.lidar_scan_lcmt import lidar_scan_lcmt
from lcmtypes.occupancy_grid_lcmt import occupancy_grid_lcmt
from lcmtypes.process_status_lcmt import process_status_lcmt
from lcmtypes.robot_pose_lcmt import robot_pose_lcmt
from lcmtypes.state_estimator_lcmt import state_estimator_lcmt
from perception.node import PerceptionNode
from perception.person_tracking import LOST
from runtime.input_bounds import hybrid_state_check
from runtime.lockstep import LockstepRuntime
from runtime.node import Node
from sim.camera import DepthCamera
from sim.config import CameraConfig
from tests.conftest import SCENARIOS

SPEED = 0.5  # robot speed along +x [m/s]
TENSION = 15.85 + 109.8 * 0.8 * SPEED  # the taut model's tension at this speed [N]
# The leash and the person's arm give under the pull, as the default sim person's do
# (perception's `tracking.leash_stiffness` is identified from that person) [N/m].
STIFFNESS = 450.0


class World(Node):
    """Synthetic robot, person and sensors (not the sim: a straight walk, exact odometry)."""

    def __init__(self, scenario: Scenario) -> None:
        super().__init__("sim")
        self.grid = OccupancyGrid.load(scenario.map_path)
        self.start = scenario.start
        self.l0 = scenario.model.leash_length
        self.cam_cfg = CameraConfig()
        self.camera = DepthCamera(self.cam_cfg, self.grid)
        self.rng = np.random.default_rng(0)
        self.pan, self.tilt = math.pi, 0.0
        self.cameras_on = True
        self.tension_on = True
        self.lidar = "ok"  # "ok", "empty" (no returns) or "off"
        self.sensor_lead_us = 0  # scans and tension stamped this far after the world's clock
        self.subscribe("gimbal_command", self.on_gimbal)
        self.every(100.0, self.odometry)
        self.every(10.0, self.scan)
        self.every(15.0, self.frame, phase_s=0.003)
        self.every(100.0, self.tension)
        self.every(50.0, self.gimbal_state)

    def truth(self, t: float | None = None) -> tuple[tuple[float, float, float], tuple]:
        t = self.now() if t is None else t
        robot = (self.start.x + SPEED * t, self.start.y, self.start.theta)
        return robot, (robot[0] - self.l0 - TENSION / STIFFNESS, robot[1])

    def on_gimbal(self, msg: gimbal_command_lcmt) -> None:
        self.pan, self.tilt = msg.pan, msg.tilt  # an ideal gimbal

    def odometry(self) -> None:
        msg = state_estimator_lcmt()
        msg.p = [SPEED * self.now(), 0.0, 0.0]  # the odometry frame starts at 0
        msg.vWorld = [SPEED, 0.0, 0.0]
        msg.vBody = [SPEED, 0.0, 0.0]
        msg.quat = [1.0, 0.0, 0.0, 0.0]
        self.publish("state_estimator", msg)

    def scan(self) -> None:
        if self.lidar == "off":
            return
        robot, _ = self.truth()
        angles = -math.pi + np.arange(360) * (2 * math.pi / 360)
        r = self.grid.ray_cast(robot[0], robot[1], robot[2] + angles, 12.0)
        if self.lidar == "empty":
            r[:] = np.inf
        msg = lidar_scan_lcmt()
        msg.utime = self.now_utime() + self.sensor_lead_us
        msg.angle_min, msg.angle_increment = -math.pi, 2 * math.pi / 360
        msg.range_min, msg.range_max = 0.15, 12.0
        msg.ranges = [float(v) if math.isfinite(v) else 0.0 for v in r]
        msg.num_ranges = 360
        msg.valid = True
        self.publish("lidar_scan", msg)

    def frame(self) -> None:
        if not self.cameras_on:
            return
        robot, person = self.truth()
        depth = self.camera.render(
            self.camera.pose(robot, self.pan, self.tilt), (*person, 0.225, 1.7)
        )
        cfg = self.cam_cfg
        msg = depth_image_lcmt()
        msg.utime = self.now_utime()
        msg.width, msg.height = cfg.width, cfg.height
        msg.fx, msg.fy, msg.cx, msg.cy = (
            self.camera.fx,
            self.camera.fy,
            self.camera.cx,
            self.camera.cy,
        )
        msg.depth_scale = 0.001
        msg.pan, msg.tilt = self.pan, self.tilt
        msg.mount_x, msg.mount_y, msg.mount_z = cfg.mount_x, cfg.mount_y, cfg.mount_z
        msg.png = DepthCamera.encode_png(self.camera.sense(depth, self.rng))
        msg.num_bytes = len(msg.png)
        msg.valid = True
        self.publish("depth_image", msg)

    def tension(self) -> None:
        if not self.tension_on:
            return
        msg = leash_tension_lcmt()
        msg.utime = self.now_utime() + self.sensor_lead_us
        msg.tension = TENSION
        msg.valid = True
        self.publish("leash_tension", msg)

    def gimbal_state(self) -> None:
        msg = gimbal_state_lcmt()
        msg.utime = self.now_utime()
        msg.pan, msg.tilt = self.pan, self.tilt
        msg.valid = True
        self.publish("gimbal_state", msg)


class Recorder:
    def __init__(self, rt: LockstepRuntime) -> None:
        self.msgs: dict[str, list] = {}
        for ch, typ in [
            ("hybrid_state", hybrid_state_lcmt),
            ("human_state", human_state_lcmt),
            ("robot_pose", robot_pose_lcmt),
            ("robot_pose_odom", robot_pose_lcmt),
            ("map", occupancy_grid_lcmt),
            ("gimbal_command", gimbal_command_lcmt),
            ("status_perception", process_status_lcmt),
        ]:
            self.msgs[ch] = []
            rt.listen(ch, lambda c, d, t=typ: self.msgs[c].append(t.decode(d)))

    def last(self, ch: str):
        return self.msgs[ch][-1]


@pytest.fixture(scope="module")
def run():
    scenario = Scenario.load(SCENARIOS / "paper_doorway")
    world = World(scenario)
    node = PerceptionNode.from_scenario(scenario, seed=0)
    rt = LockstepRuntime([world, node])
    rec = Recorder(rt)
    rt.run_for(5.0)
    return rt, world, node, rec


def test_hybrid_state_matches_the_truth(run):
    _, world, _, rec = run
    hs = [m for m in rec.msgs["hybrid_state"] if m.utime >= 3_000_000]
    assert len(hs) >= 99  # 50 Hz over the last 2 s
    assert all(m.valid for m in hs)
    for m in hs[::10]:
        robot, person = world.truth(m.utime * 1e-6)
        assert (m.x, m.y) == pytest.approx(robot[:2], abs=0.05)
        assert m.theta == pytest.approx(robot[2], abs=0.02)
        assert m.phi == pytest.approx(0.0, abs=0.08)  # straight behind
        # taut: at least l0, else where the person trails (the pull stretches leash and arm)
        assert m.l >= 1.2 and m.l == pytest.approx(math.dist(robot[:2], person), abs=0.05)
        assert m.mode == TAUT
        assert m.tension == pytest.approx(59.8, abs=1.0)
        assert m.tension_age <= 0.011 and m.pose_age <= 0.11 and m.person_age <= 0.1
    human = rec.last("human_state")
    _, person = world.truth(human.utime * 1e-6)
    assert math.hypot(human.x - person[0], human.y - person[1]) < 0.1
    assert human.vx == pytest.approx(SPEED, abs=0.15) and human.track_state == 2
    assert human.visible and human.valid


def test_sensor_stamps_a_little_ahead_of_the_clock_give_age_zero_not_a_malformed_state():
    """In real time a scan or tension sample can be stamped just after perception's clock; the
    hybrid state must then say age 0 and stay valid, not carry a negative age that planning and
    control drop as malformed (seen in `make run-robot`: -0.24 ms)."""
    scenario = Scenario.load(SCENARIOS / "paper_doorway")
    world = World(scenario)
    world.sensor_lead_us = 300
    node = PerceptionNode.from_scenario(scenario, seed=0)
    rt = LockstepRuntime([world, node])
    rec = Recorder(rt)
    rt.run_for(3.0)
    check = hybrid_state_check(scenario.model)
    hs = [m for m in rec.msgs["hybrid_state"] if m.utime >= 2_000_000]
    assert len(hs) >= 49
    assert all(check(m) is None for m in hs), [check(m) for m in hs if check(m)][:3]
    assert all(m.valid for m in hs)
    assert min(min(m.pose_age, m.tension_age) for m in hs) == 0.0  # some stamps were ahead


def test_other_outputs_and_rates(run):
    _, _, node, rec = run
    assert 48 <= len(rec.msgs["robot_pose"]) <= 51  # scan rate, 10 Hz
    assert len(rec.msgs["robot_pose_odom"]) == 501  # 100 Hz incl. t = 0
    assert len(rec.msgs["map"]) == 3  # 0.5 Hz: t = 0, 2, 4
    assert rec.last("map").width == node.grid.width and rec.last("map").valid
    pose = rec.last("robot_pose")
    assert pose.status == 0 and pose.valid and pose.quality > 0.6
    cmd = rec.last("gimbal_command")
    assert cmd.pan == pytest.approx(math.pi, abs=0.1)  # the person is straight behind
    assert cmd.tilt < 0  # the torso is above the 0.45 m camera: looks up
    detail = json.loads(rec.last("status_perception").detail)
    assert detail["track_state"] == "tracking" and detail["hybrid_valid"]
    assert detail["bad_frames"] == 0 and detail["bad_scans"] == 0


def test_garbage_is_survived_flagged_and_makes_the_output_invalid(run):
    rt, world, node, rec = run
    base_decode = node.decode_errors
    # Undecodable PNG, wrong size, garbage bytes, NaN and empty scans.
    bad_png = depth_image_lcmt()
    bad_png.width, bad_png.height, bad_png.fx, bad_png.fy = 320, 240, 190.0, 190.0
    bad_png.cx, bad_png.cy, bad_png.depth_scale, bad_png.valid = 159.5, 119.5, 0.001, True
    bad_png.png = b"\x89PNG not really"
    bad_png.num_bytes = len(bad_png.png)
    rt.inject("depth_image", bad_png.encode())
    wrong = depth_image_lcmt()
    wrong.width, wrong.height, wrong.fx, wrong.fy, wrong.depth_scale = 64, 48, 50.0, 50.0, 0.001
    wrong.valid = True
    wrong.png = DepthCamera.encode_png(np.zeros((240, 320), np.uint16))
    wrong.num_bytes = len(wrong.png)
    rt.inject("depth_image", wrong.encode())
    rt.inject("depth_image", b"\x00\x01 garbage")
    nan_scan = lidar_scan_lcmt()
    nan_scan.angle_min, nan_scan.angle_increment, nan_scan.range_max = -math.pi, 0.0175, 12.0
    nan_scan.ranges = [float("nan")] * 360
    nan_scan.num_ranges, nan_scan.valid = 360, True
    rt.inject("lidar_scan", nan_scan.encode())
    empty = lidar_scan_lcmt()
    empty.valid = True
    rt.inject("lidar_scan", empty.encode())
    rt.run_for(1.0)
    detail = json.loads(rec.last("status_perception").detail)
    assert detail["bad_frames"] == 2 and "size" in detail["last_frame_problem"]
    assert node.decode_errors == base_decode + 1
    assert detail["bad_scans"] >= 2
    assert node.handler_errors == 0
    assert rec.last("hybrid_state").valid  # the good stream goes on

    # The person leaves the camera: coasting, then lost -> invalid, with the reason.
    world.cameras_on = False
    rt.run_for(2.0)
    assert not rec.last("hybrid_state").valid
    human = rec.last("human_state")
    assert human.track_state == LOST and not human.valid and not human.visible
    status = rec.last("status_perception")
    assert status.state == 2 and "person" in json.loads(status.detail)["hybrid_reason"]
    # Back in view: re-acquired, valid again.
    world.cameras_on = True
    rt.run_for(1.5)
    assert rec.last("hybrid_state").valid
    # The load cell goes silent: invalid within the tension timeout, mode not taut.
    world.tension_on = False
    rt.run_for(0.3)
    last = rec.last("hybrid_state")
    assert not last.valid and last.mode == SLACK and last.tension_age > 0.1
    assert all(math.isfinite(v) for v in (last.x, last.phi, last.l, last.tension))
    world.tension_on = True
    rt.run_for(0.5)
    assert rec.last("hybrid_state").valid


def test_lidar_loss_makes_the_pose_and_the_hybrid_state_invalid(run):
    rt, world, _, rec = run
    # Scans without a single return: the localizer is lost after a few, and says so.
    world.lidar = "empty"
    rt.run_for(1.0)
    pose = rec.last("robot_pose")
    assert pose.status == 3 and not pose.valid and pose.reason
    assert not rec.last("hybrid_state").valid
    assert "pose" in json.loads(rec.last("status_perception").detail)["hybrid_reason"]
    # No scans at all: the fix ages out.
    world.lidar = "ok"
    rt.run_for(2.0)
    assert rec.last("hybrid_state").valid
    world.lidar = "off"
    rt.run_for(1.0)
    last = rec.last("hybrid_state")
    assert not last.valid and last.pose_age > 0.5

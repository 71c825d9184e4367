"""The sim as a node: lockstep determinism, what it publishes, bad gamepad input."""

from __future__ import annotations

import math
import subprocess
import sys
import time

import cv2
import lcm
import numpy as np
import pytest

from domain.config import ConfigError
from domain.scenario import Scenario
from lcmtypes.depth_image_lcmt import depth_image_lcmt
from lcmtypes.gamepad_lcmt import gamepad_lcmt
from lcmtypes.gimbal_command_lcmt import gimbal_command_lcmt
from lcmtypes.gimbal_state_lcmt import gimbal_state_lcmt
from lcmtypes.lidar_scan_lcmt import lidar_scan_lcmt
from lcmtypes.sim_ground_truth_lcmt import sim_ground_truth_lcmt
from lcmtypes.state_estimator_lcmt import state_estimator_lcmt
from runtime.lockstep import LockstepRuntime
from runtime.services import service
from sim.node import SimNode
from sim.robot import Command
from tests.conftest import ROOT, SCENARIOS
from tests.sim.common import Commander


def walk(t: float) -> Command:
    return Command(0.6, 0.0, 0.3 * math.sin(t))


def run(seed: int, seconds: float = 2.0) -> list[tuple[int, str, bytes]]:
    scenario = Scenario.load(SCENARIOS / "open_room")
    rt = LockstepRuntime([SimNode.from_scenario(scenario, seed=seed), Commander(walk)], record=True)
    rt.run_for(seconds)
    return rt.recorded


def test_same_seed_gives_the_same_run():
    a = run(5)
    assert a == run(5)  # identical message logs, byte for byte
    assert a != run(6)


def test_publishes_every_channel_at_its_rate_with_consistent_content():
    log = run(0, 2.0)
    counts: dict[str, int] = {}
    for _, ch, _ in log:
        counts[ch] = counts.get(ch, 0) + 1
    for ch in (
        "state_estimator",
        "leash_tension",
        "gimbal_state",
        "sim_ground_truth",
        "lidar_scan",
        "depth_image",
    ):
        expected = service(ch).rate_hz * 2.0
        assert abs(counts[ch] - expected) <= 1, (ch, counts[ch])
    gts = [sim_ground_truth_lcmt.decode(d) for _, ch, d in log if ch == "sim_ground_truth"]
    last = gts[-1]
    scenario = Scenario.load(SCENARIOS / "open_room")
    assert last.valid and last.robot_x > scenario.start.x + 0.5  # it walked
    assert last.robot_collisions == last.person_collisions == 0 and last.last_collision_who == -1
    assert (
        abs(
            last.leash_length
            - math.hypot(last.robot_x - last.person_x, last.robot_y - last.person_y)
        )
        < 1e-5
    )
    # Odometry starts at 0 in its own frame and stays close to the true displacement.
    se = [state_estimator_lcmt.decode(d) for _, ch, d in log if ch == "state_estimator"]
    assert tuple(se[0].p[:2]) == (0.0, 0.0)
    moved = math.hypot(last.robot_x - scenario.start.x, last.robot_y - scenario.start.y)
    assert abs(math.hypot(*se[-1].p[:2]) - moved) < 0.1
    w, x, y, z = se[-1].quat
    assert abs(math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)) - se[-1].rpy[2]) < 1e-5
    scan = [lidar_scan_lcmt.decode(d) for _, ch, d in log if ch == "lidar_scan"][-1]
    assert scan.num_ranges == 360 and abs(scan.angle_min + math.pi) < 1e-6
    gt = next(g for g in gts if g.utime == scan.utime)  # the truth at the scan's time
    bearing = math.atan2(gt.person_y - gt.robot_y, gt.person_x - gt.robot_x) - gt.robot_theta
    beam = round((bearing + math.pi) / scan.angle_increment) % 360
    near = [r for r in scan.ranges[beam - 1 : beam + 2] if r > 0]  # the person occludes
    assert near and abs(min(near) - (gt.leash_length - 0.225)) < 0.05
    img = [depth_image_lcmt.decode(d) for _, ch, d in log if ch == "depth_image"][-1]
    depth = cv2.imdecode(np.frombuffer(img.png, np.uint8), cv2.IMREAD_UNCHANGED)
    assert depth.shape == (img.height, img.width) and depth.dtype == np.uint16
    assert img.depth_scale == np.float32(0.001) and img.mount_z > 0


def test_nan_gamepad_is_counted_and_ignored_and_the_robot_then_stops():
    scenario = Scenario.load(SCENARIOS / "open_room")
    sim = SimNode.from_scenario(scenario, seed=0)
    rt = LockstepRuntime([sim, Commander(lambda t: Command(0.5, 0.0, 0.0) if t < 1.0 else None)])
    rt.run_for(1.0)
    v_before = sim.world.robot_velocity[0]
    assert v_before > 0.3
    bad = gamepad_lcmt()
    bad.leftStickAnalog = [0.0, float("nan")]
    bad.rightStickAnalog = [0.0, 0.0]
    for _ in range(30):  # 0.3 s of NaN commands only
        rt.inject("interface", bad.encode())
        rt.run_for(0.01)
    assert sim.nonfinite_drops == 30
    assert all(math.isfinite(v) for v in sim.world.robot_pose)
    rt.run_for(0.5)
    assert abs(sim.world.robot_velocity[0]) < 0.05  # watchdog: no last command forever
    assert sim.world.command_timeouts == 1


def test_config_errors_name_the_key(tmp_path):
    bad = tmp_path / "scenario.yaml"
    text = (SCENARIOS / "open_room" / "scenario.yaml").read_text()
    map_path = (SCENARIOS / "open_room" / "map.yaml").resolve()
    bad.write_text(text.replace("map: map.yaml", f"map: {map_path}") + "sim: {rates: {lidar: 0}}\n")
    with pytest.raises(ConfigError, match=r"sim\.rates: lidar must be positive"):
        SimNode.from_scenario(Scenario.load(bad), seed=0)


def test_sim_process_runs_on_real_lcm(test_lcm_url):
    lc = lcm.LCM(test_lcm_url)
    seen: dict[str, int] = {}
    lc.subscribe(".*", lambda ch, data: seen.__setitem__(ch, seen.get(ch, 0) + 1))
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "apps.sim",
            "--scenario",
            str(SCENARIOS / "open_room"),
            "--lcm-url",
            test_lcm_url,
            "--duration",
            "3",
        ],
        cwd=ROOT,
    )
    deadline = time.monotonic() + 15.0
    while proc.poll() is None and time.monotonic() < deadline:
        lc.handle_timeout(50)
    assert proc.wait(5) == 0
    for ch in (
        "state_estimator",
        "lidar_scan",
        "depth_image",
        "leash_tension",
        "gimbal_state",
        "sim_ground_truth",
        "status_sim",
    ):
        assert seen.get(ch, 0) > 0, ch


def test_scenario_sim_section_overrides_and_gimbal_commands(tmp_path):
    text = (SCENARIOS / "open_room" / "scenario.yaml").read_text()
    map_path = (SCENARIOS / "open_room" / "map.yaml").resolve()
    path = tmp_path / "scenario.yaml"
    path.write_text(
        text.replace("map: map.yaml", f"map: {map_path}")
        + "sim: {camera: {width: 160, height: 120}, leash: {length: 1.0}}\n"
    )
    sim = SimNode.from_scenario(Scenario.load(path), seed=0)
    assert sim.world.leash.length == 1.0
    frames: list[depth_image_lcmt] = []
    states: list[gimbal_state_lcmt] = []
    rt = LockstepRuntime([sim])
    rt.listen("depth_image", lambda ch, d: frames.append(depth_image_lcmt.decode(d)))
    rt.listen("gimbal_state", lambda ch, d: states.append(gimbal_state_lcmt.decode(d)))
    cmd = gimbal_command_lcmt()
    cmd.pan, cmd.tilt, cmd.valid = 2.0, 0.3, True
    rt.run_for(0.1)
    rt.inject("gimbal_command", cmd.encode())
    rt.run_for(1.0)
    assert (frames[-1].width, frames[-1].height) == (160, 120)
    assert abs(states[-1].pan - 2.0) < 1e-6 and abs(states[-1].tilt - 0.3) < 1e-6
    for s in states:  # slewing at the 4 rad/s pan rate limit from pi, commanded at 0.1 s
        t = s.utime * 1e-6
        expected = math.pi if t <= 0.1 else max(2.0, math.pi - 4.0 * (t - 0.1))
        assert abs(s.pan - expected) < 0.01, (t, s.pan, expected)
    assert abs(frames[-1].pan - 2.0) < 1e-6  # frames carry the pan they were taken at

"""`apps.launch --real-robot --hardware FILE` with all three drivers on fakes: a fake robot
(the sim's world answering `interface` with `state_estimator`), a fake RPLIDAR fed by the sim's
ray caster and a fake gimbal/leash board on pseudo-terminals, and the folder camera on the real
Kinect frames. The launcher starts the drivers the file names, and stops them on timeout, on
Ctrl-C and when a driver fails at start (its one-line error in its log): none outlives it."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import lcm
import pytest

from bench.fault_processes import live_command_lines
from lcmtypes.process_status_lcmt import process_status_lcmt
from tests.conftest import ROOT, SCENARIOS, SHARED_DATA, private_lcm_url

RGBD = SHARED_DATA / "rgbd"
# The camera driver replays the shared real frames: without them there is no camera to start.
pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(not RGBD.is_dir(), reason="shared real data not present"),
]
DRIVERS = ("rplidar", "camera", "gimbal_leash")


@pytest.fixture
def fake_robot(tmp_path):
    url = private_lcm_url(2)
    links = tmp_path / "ttyUSB0", tmp_path / "ttyACM0"
    cmd = [sys.executable, "-m", "tests.drivers.fake_robot", "--scenario",
           str(SCENARIOS / "open_room"), "--lcm-url", url, "--lidar", str(links[0]),
           "--board", str(links[1])]  # fmt: skip
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "plugged"
    hw = tmp_path / "hardware.yaml"
    hw.write_text(
        f"rplidar: {{port: {links[0]}}}\n"
        f"camera: {{source: {RGBD}, intrinsics: {RGBD / 'no_person_intrinsics.xml'}}}\n"
        f"gimbal_leash:\n  port: {links[1]}\n"
        "  tension: {offset_counts: 8400.0, newtons_per_count: 0.01}\n"
    )
    yield url, hw
    proc.terminate()
    proc.wait(10)


def _launch(url: str, hw: Path, runs: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "apps.launch", "--scenario", str(SCENARIOS / "open_room"),
            "--real-robot", "--hardware", str(hw), "--lcm-url", url, "--runs-dir", str(runs),
            *extra]  # fmt: skip


def _drivers_alive(hw: Path) -> list[str]:
    """Live processes started with this hardware file."""
    return [a for a in live_command_lines() if f"--hardware {hw}" in a and "apps.launch" not in a]


def _heartbeats(log_path: Path) -> dict[str, list[process_status_lcmt]]:
    beats: dict[str, list] = {name: [] for name in DRIVERS}
    channels = set()
    for event in lcm.EventLog(str(log_path), "r"):
        channels.add(event.channel)
        name = event.channel.removeprefix("status_")
        if name in beats:
            beats[name].append(process_status_lcmt.decode(event.data))
    return beats, channels


def test_launcher_starts_the_drivers_and_stops_them_on_timeout(fake_robot, tmp_path):
    url, hw = fake_robot
    done = subprocess.run(
        _launch(url, hw, tmp_path / "runs", "--timeout", "10"),
        cwd=ROOT, capture_output=True, text=True, timeout=180,
    )  # fmt: skip
    out = done.stdout
    assert f"starting the drivers of {hw}: rplidar, camera, gimbal_leash" in out, out
    assert "timeout: no arrival within 10 s" in out, out[-3000:] + done.stderr[-3000:]
    assert _drivers_alive(hw) == []
    run_dir = Path(out.strip().splitlines()[-1])
    info = json.loads((run_dir / "run.json").read_text())
    assert info["hardware"] == str(hw) and info["drivers"] == list(DRIVERS)
    for name in DRIVERS:
        assert "ready" in (run_dir / f"{name}.log").read_text()
    beats, channels = _heartbeats(run_dir / "run.lcmlog")
    assert {"lidar_scan", "depth_image", "leash_tension", "gimbal_state"} <= channels
    for name, msgs in beats.items():
        assert any(m.state == 1 for m in msgs), f"{name} never ran"
        assert msgs[-1].state == 4, f"{name} did not stop cleanly"
    lidar = json.loads(next(m for m in reversed(beats["rplidar"]) if m.state == 1).detail)
    assert lidar["scans"] > 20 and lidar["returns_per_scan"] > 100  # the room's walls
    board = json.loads(next(m for m in reversed(beats["gimbal_leash"]) if m.state == 1).detail)
    assert board["commands"] > 10  # perception points the gimbal through the driver


def test_ctrl_c_stops_the_drivers_too(fake_robot, tmp_path):
    url, hw = fake_robot
    proc = subprocess.Popen(
        _launch(url, hw, tmp_path / "runs", "--timeout", "60"), cwd=ROOT,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 60
        while len(_drivers_alive(hw)) < 3 and time.monotonic() < deadline:
            time.sleep(0.2)
        assert len(_drivers_alive(hw)) == 3
        time.sleep(5.0)  # running
        os.kill(proc.pid, signal.SIGINT)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert "interrupted" in out, out[-2000:] + err[-2000:]
    assert _drivers_alive(hw) == []


def test_a_driver_that_fails_at_start_ends_the_mission_and_stops_the_rest(fake_robot, tmp_path):
    url, hw = fake_robot
    wrong = tmp_path / "wrong.yaml"  # the lidar driver pointed at the gimbal/leash board
    board_port = str(tmp_path / "ttyACM0")
    rplidar, camera, *_ = hw.read_text().splitlines()
    wrong.write_text(f"rplidar: {{port: {board_port}}}\n{camera}\n")
    assert rplidar.startswith("rplidar:") and camera.startswith("camera:")
    done = subprocess.run(
        _launch(url, wrong, tmp_path / "runs", "--timeout", "60"),
        cwd=ROOT, capture_output=True, text=True, timeout=180,
    )  # fmt: skip
    assert done.returncode == 1
    # A configuration error is not restarted: the mission fails at once, saying what is wrong.
    why = f"rplidar: error: rplidar {board_port}: no RPLIDAR answer to GET_HEALTH"
    assert f"crashed: {why}" in done.stdout, done.stdout[-2000:]
    assert "restarting" not in done.stdout, done.stdout[-2000:]
    assert "failed: " in done.stdout, done.stdout[-2000:]
    assert _drivers_alive(wrong) == []
    run_dir = Path(done.stdout.strip().splitlines()[-1])
    (line,) = (run_dir / "rplidar.log").read_text().strip().splitlines()
    assert line.startswith(f"error: rplidar {board_port}: no RPLIDAR answer to GET_HEALTH")

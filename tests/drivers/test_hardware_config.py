"""The hardware file: typed validation like a scenario's, the example in config/, the
launcher's process table for the drivers, and its one-line refusal of a missing device."""

from __future__ import annotations

import subprocess
import sys

import pytest

from apps.processes import PROCESSES, LaunchOptions
from domain.config import ConfigError
from drivers.config import Hardware
from tests.conftest import ROOT, SCENARIOS


def test_the_example_hardware_file_is_valid():
    hw = Hardware.load(ROOT / "config" / "hardware.yaml")
    assert hw.drivers() == ("rplidar", "camera", "gimbal_leash")
    assert hw.rplidar.port == "/dev/ttyUSB0" and hw.rplidar.baud == 115200
    assert hw.camera.intrinsics == str(ROOT / "config" / "camera_intrinsics.yaml")
    assert hw.gimbal_leash.tension.newtons(1000.0) == pytest.approx(2.1)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("rplidar: {port: /dev/x, baud: fast}", "rplidar.baud: expected an integer, got 'fast'"),
        ("rplidar: {prot: /dev/x}", "rplidar.prot: unknown key"),
        ("rplidar: {baud: 115200}", "rplidar.port: missing required key"),
        ("lidar: {port: /dev/x}", ".lidar: unknown key"),
        ("gimbal_leash: {port: /dev/x, tension: {newtons_per_count: 0}}", "must be non-zero"),
        ("camera: {source: x, intrinsics: y, rate_hz: -1}", "rate_hz must be positive"),
    ],
)
def test_mistakes_name_the_file_and_key(tmp_path, text, message):
    path = tmp_path / "hardware.yaml"
    path.write_text(text + "\n")
    with pytest.raises(ConfigError) as err:
        Hardware.load(path)
    assert str(err.value).startswith(str(path)) and message in str(err.value)


def test_drivers_run_only_on_the_real_robot_and_only_when_configured():
    sim = LaunchOptions("s.yaml", 0, "udpm://239.255.76.67:7667?ttl=0", "run.lcmlog")
    real = LaunchOptions(**{**vars(sim), "real_robot": True, "hardware": "/hw.yaml",
                            "drivers": ("rplidar", "camera")})  # fmt: skip
    specs = {p.name: p for p in PROCESSES}
    names = [p.name for p in PROCESSES]
    assert names.index("rplidar") < names.index("perception")  # drivers before their readers
    for name in ("rplidar", "camera", "gimbal_leash"):
        assert not specs[name].should_run(sim)
    assert specs["rplidar"].should_run(real) and specs["camera"].should_run(real)
    assert not specs["gimbal_leash"].should_run(real) and not specs["sim"].should_run(real)
    assert specs["camera"].argv(real)[1:] == [
        "-m", "apps.camera", "--hardware", "/hw.yaml", "--lcm-url", sim.lcm_url,
    ]  # fmt: skip


def _launch(*args: str) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "apps.launch", "--scenario", str(SCENARIOS / "open_room"), *args]
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=60)


def test_launcher_refuses_a_missing_device_in_one_line(tmp_path):
    hw = tmp_path / "hardware.yaml"
    hw.write_text(f"rplidar: {{port: {tmp_path / 'ttyUSB7'}}}\n")
    done = _launch("--real-robot", "--hardware", str(hw), "--runs-dir", str(tmp_path / "runs"))
    assert done.returncode == 2
    assert done.stderr.strip() == (
        f"error: {hw}: rplidar: {tmp_path / 'ttyUSB7'}: no such device or file"
    )
    assert not (tmp_path / "runs").exists()  # nothing was started
    done = _launch("--hardware", str(hw))
    assert done.returncode == 2 and "add --real-robot" in done.stderr

"""The gimbal + leash load-cell driver: the line protocol, and the driver process against a
fake board on a pseudo-terminal (split lines, wrong checksums, noise, a load-cell fault,
silence, unplug and replug), judged by its `gimbal_state` / `leash_tension` messages and by
the set-points the board received; and the two-point calibration."""

from __future__ import annotations

import lcm
import pytest

from drivers import DeviceError
from drivers import gimbal_leash_protocol as glp
from drivers.config import GimbalLeashConfig
from drivers.gimbal_leash import calibrate, two_point
from lcmtypes.gimbal_command_lcmt import gimbal_command_lcmt
from tests.drivers.common import Bus, start_driver, stop, wait
from tests.drivers.fakes import FakeGimbalLeash, FakeRplidar, wall_ranges_mm

CHANNELS = ("gimbal_state", "leash_tension", "status_gimbal_leash")


def test_sentences_and_checksums():
    assert glp.encode("G", 3142, 150) == b"$G,3142,150*77\r\n"
    assert glp.decode(b"$G,3142,150*77\r\n") == ("G", ["3142", "150"])
    with pytest.raises(glp.SentenceError, match="checksum"):
        glp.decode(b"$G,3142,151*77\r\n")
    with pytest.raises(glp.SentenceError):
        glp.decode(b"G,3142,150*77")


def test_line_stream_reassembles_split_lines_and_counts_noise():
    stream = glp.LineStream()
    wire = (
        glp.encode("L", 10, 8400)
        + b"\x00\xff#noise"
        + glp.encode("A", 20, 3142, 150).replace(b"3142", b"3143")  # checksum now wrong
        + b"$L,30,84"  # cut short by the next sentence
        + glp.encode("L", 40, 8410)
    )
    got = []
    for i in range(0, len(wire), 3):
        got += stream.feed(wire[i : i + 3])
    assert got == [("L", ["10", "8400"]), ("L", ["40", "8410"])]
    assert stream.bad_lines == 2 and stream.bad_bytes == len(b"\x00\xff#noise")


def test_two_point_calibration_and_its_errors():
    cal = two_point(8400.0, 13300.0, 49.0)
    assert cal.offset_counts == 8400.0 and cal.newtons(13300.0) == pytest.approx(49.0)
    assert cal.newtons(8400.0) == 0.0
    with pytest.raises(DeviceError, match="did not change"):
        two_point(8400.0, 8400.2, 49.0)


def _hardware(tmp_path, link, **tension) -> str:
    path = tmp_path / "hardware.yaml"
    block = ", ".join(f"{k}: {v}" for k, v in tension.items())
    path.write_text(f"gimbal_leash:\n  port: {link}\n  tension: {{{block}}}\n")
    return str(path)


def _command(lc: lcm.LCM, pan: float, tilt: float) -> None:
    msg = gimbal_command_lcmt()
    msg.pan, msg.tilt, msg.valid = pan, tilt, True
    lc.publish("gimbal_command", msg.encode())


def test_driver_follows_commands_and_reports_newtons_through_faults_and_replug(
    tmp_path, test_lcm_url
):
    fake = FakeGimbalLeash(tmp_path / "ttyACM0", offset=8400.0, newtons_per_count=0.01)
    fake.force_n = 35.0
    fake.corrupt_every = 25  # every 25th sentence arrives with a wrong checksum
    fake.plug()
    hw = _hardware(tmp_path, fake.link, offset_counts=8400.0, newtons_per_count=0.01)
    bus = Bus(test_lcm_url, CHANNELS)
    proc = start_driver("apps.gimbal_leash", "--hardware", hw, url=test_lcm_url)
    try:
        tension, gimbal = bus.heard["leash_tension"], bus.heard["gimbal_state"]
        assert bus.pump(15, lambda: len(tension) > 40 and len(gimbal) > 20), "no readings"
        assert all(m.valid and m.tension == pytest.approx(35.0, abs=0.01) for m in tension)
        fake.garbage = b"\x00\x00\xfe"  # line noise between two sentences
        for _ in range(5):
            _command(bus.lc, 1.0, 1.4)  # tilt beyond its 1.0 rad limit: clamped
            bus.pump(0.1)
        assert bus.pump(3, lambda: abs(gimbal[-1].pan - 1.0) < 1e-3 and gimbal[-1].tilt > 0.99)
        assert fake.commands[-1] == (1.0, 1.0)
        bus.pump(1.2)
        state, _, detail = bus.status("gimbal_leash")
        assert state == 1 and detail["version"] == glp.PROTOCOL_VERSION
        assert detail["bad_lines"] >= 3 and detail["bad_bytes"] == 3

        # One error line between the board's 80 Hz readings: the driver publishes an invalid
        # tension at once and a valid one at the next reading, so the invalid one is looked for
        # among all those since. The line comes from the board's loop (written from the test's
        # thread it could interleave with a reading's bytes), uncorrupted (line noise was
        # tested above; a corrupted error line is rightly dropped): both made this flaky.
        fake.corrupt_every = 0
        since = len(tension)
        fake.faults.append((glp.ERROR_LOAD_CELL, "HX711 not ready"))
        assert bus.pump(3, lambda: any(not m.valid for m in tension[since:]))
        fake.force_n = 10.0
        assert bus.pump(3, lambda: tension[-1].valid and abs(tension[-1].tension - 10) < 0.02)

        fake.silent = True
        assert bus.pump(5, lambda: bus.status("gimbal_leash")[0] == 3)
        assert "silent for 0.5 s" in bus.status("gimbal_leash")[1]
        fake.silent = False
        assert bus.pump(5, lambda: bus.status("gimbal_leash")[0] == 1)  # reconnected
        fake.unplug()
        bus.pump(0.3)  # what was already on its way
        n = len(tension)
        bus.pump(1.5)
        assert len(tension) == n and bus.status("gimbal_leash")[0] == 3
        fake.plug()
        assert bus.pump(10, lambda: len(tension) > n + 20), "no readings after replugging"
        bus.pump(1.2)
        state, _, detail = bus.status("gimbal_leash")
        assert state == 1 and detail["reconnects"] >= 2
    finally:
        code, _, err = stop(proc)
        fake.unplug()
    assert code == 0, err
    stamps = [m.utime for m in tension]
    assert stamps == sorted(stamps)


def test_wrong_device_and_missing_device_are_one_line_errors(tmp_path, test_lcm_url):
    lidar = FakeRplidar(tmp_path / "ttyUSB0", wall_ranges_mm)  # a lidar where the board should be
    lidar.plug()
    try:
        proc = start_driver("apps.gimbal_leash", "--port", str(lidar.link), url=test_lcm_url)
        code, _, err = stop(wait(proc, 20))
    finally:
        lidar.unplug()
    assert code == 2
    (line,) = err.strip().splitlines()
    assert line.startswith(f"error: gimbal_leash {lidar.link}: no '$gimbal_leash' hello")
    proc = start_driver("apps.gimbal_leash", "--port", str(tmp_path / "nope"), url=test_lcm_url)
    code, _, err = stop(wait(proc, 20))
    assert code == 2 and err.strip() == (
        f"error: gimbal_leash {tmp_path / 'nope'}: cannot open: No such file or directory"
    )


def test_calibration_recovers_the_load_cells_offset_and_scale(tmp_path):
    fake = FakeGimbalLeash(tmp_path / "ttyACM0", offset=8123.0, newtons_per_count=0.0125)
    fake.noise_counts = 3.0
    fake.plug()
    steps = []

    def prompt(text: str) -> None:
        steps.append(text)
        fake.force_n = 0.0 if len(steps) == 1 else 49.0  # unloaded, then a 5 kg mass

    try:
        cal = calibrate(GimbalLeashConfig(str(fake.link)), 49.0, prompt, average_s=0.8, boot_s=0.3)
    finally:
        fake.unplug()
    assert len(steps) == 2 and "Unload" in steps[0] and "49 N" in steps[1]
    assert cal.offset_counts == pytest.approx(8123.0, abs=1.0)
    assert cal.newtons_per_count == pytest.approx(0.0125, rel=0.002)

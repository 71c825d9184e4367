"""The RPLIDAR driver: its protocol bytes, revolution assembly, and the driver process against
a faithful fake A1 on a pseudo-terminal (split reads, garbage, a health error, silence,
unplug and replug), judged by the `lidar_scan` messages it publishes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drivers import rplidar_protocol as rp
from drivers.scan_assembly import RevolutionAssembler
from tests.drivers.common import Bus, start_driver, stop, wait
from tests.drivers.fakes import FakeGimbalLeash, FakeRplidar, expected_grid, wall_ranges_mm

CHANNELS = ("lidar_scan", "status_rplidar")
N = 360
INC = 2 * math.pi / N


# --- protocol ---------------------------------------------------------------------------------
def test_request_and_descriptor_bytes_are_the_documented_ones():
    assert rp.request(rp.CMD_SCAN) == bytes.fromhex("A520")
    assert rp.request(rp.CMD_STOP) == bytes.fromhex("A525")
    assert rp.request(rp.CMD_RESET) == bytes.fromhex("A540")
    assert rp.request(rp.CMD_GET_INFO) == bytes.fromhex("A550")
    assert rp.request(rp.CMD_GET_HEALTH) == bytes.fromhex("A552")
    assert rp.SCAN_DESCRIPTOR.encode() == bytes.fromhex("A55A0500004081")
    assert rp.INFO_DESCRIPTOR.encode() == bytes.fromhex("A55A1400000004")
    assert rp.HEALTH_DESCRIPTOR.encode() == bytes.fromhex("A55A0300000006")
    assert rp.Descriptor.decode(bytes.fromhex("A55A0500004081")) == rp.SCAN_DESCRIPTOR


def test_measurement_node_bit_layout():
    # Start flag, quality 47, 90.5 deg, 1234.25 mm.
    m = rp.Measurement(True, 47, round(90.5 * 64), round(1234.25 * 4))
    b = m.encode()
    assert b[0] == (47 << 2) | 0b01  # S = 1, !S = 0
    assert b[1] & 1 == 1  # check bit
    assert ((b[2] << 7) | (b[1] >> 1)) == 5792
    assert int.from_bytes(b[3:5], "little") == 4937
    assert rp.node_checks(b) and rp.decode_node(b) == m
    assert m.angle_deg == 90.5 and m.distance_m == pytest.approx(1.23425)
    assert not rp.node_checks(bytes([b[0] | 0b10, *b[1:]]))  # S and !S both set
    assert not rp.node_checks(bytes([b[0], b[1] & 0xFE, *b[2:]]))  # check bit cleared


def test_stream_decodes_byte_by_byte_and_resynchronises_after_garbage():
    rng = np.random.default_rng(3)
    nodes = [rp.Measurement(i == 0, 47, i * 64, 1000 + i) for i in range(120)]  # 1 deg apart
    wire = bytearray(rp.SCAN_DESCRIPTOR.encode())
    junk = 0
    for i, m in enumerate(nodes):
        wire += m.encode()
        if i % 10 == 5:
            g = rng.integers(0, 256, 1 + i % 7, dtype=np.uint8).tobytes()
            wire += g
            junk += len(g)
    stream = rp.ResponseStream()
    got = []
    for byte in wire:  # worst case: every read returns one byte
        got += stream.feed(bytes([byte]))
    assert got[0] == rp.SCAN_DESCRIPTOR
    decoded = got[1:]
    # Noise never decodes as a node; at most the node before each burst is lost with it.
    assert all(m in nodes for m in decoded)
    assert [nodes.index(m) for m in decoded] == sorted(nodes.index(m) for m in decoded)
    bursts = 12  # and the last CONFIRM nodes wait for the ones that would confirm them
    assert len(decoded) >= len(nodes) - (bursts + 1) * rp.CONFIRM
    assert stream.bad_bytes == junk + 5 * (len(nodes) - rp.CONFIRM - len(decoded))


def test_stream_skips_a_boot_banner_before_a_descriptor():
    stream = rp.ResponseStream()
    health = rp.DeviceHealth(rp.HEALTH_WARNING, 0x8001)
    wire = b"RP LIDAR System.\r\n" + rp.HEALTH_DESCRIPTOR.encode() + health.encode()
    events = stream.feed(wire[:25]) + stream.feed(wire[25:])
    assert events == [rp.HEALTH_DESCRIPTOR, (rp.HEALTH_DESCRIPTOR, health.encode())]
    assert stream.bad_bytes == len(b"RP LIDAR System.\r\n")


def test_assembler_starts_at_the_start_flag_and_flips_to_counter_clockwise():
    asm = RevolutionAssembler(N, 0.15, 12.0)
    assert asm.add(rp.Measurement(False, 47, 100 * 64, 4000)) is None  # partial turn: dropped
    for deg in range(0, 360):
        assert asm.add(rp.Measurement(deg == 0, 47, deg * 64, 4000 + 4 * deg)) is None
    rev = asm.add(rp.Measurement(True, 47, 0, 4000))
    assert rev is not None and rev.samples == 360
    # 90 deg clockwise on the device = -90 deg counter-clockwise = beam 90 from -pi.
    assert rev.ranges[90] == pytest.approx((4000 + 4 * 90) / 4000)
    assert rev.ranges[180] == pytest.approx(1.0)  # straight ahead
    assert rev.ranges[270] == pytest.approx((4000 + 4 * 270) / 4000)  # 270 cw = +90 ccw


# --- the driver process against the fake device -------------------------------------------
def _check_scans(fake: FakeRplidar, scans: list, *, min_kept: float = 1.0, junk: int = 0) -> int:
    """Every published scan is one revolution the fake sent: each range it holds is exactly one
    the fake sent, on the beam nearest that return's angle, and at least `min_kept` of the
    revolution's returns are there (line noise costs the nodes before a burst). Up to `junk`
    beams in all may hold noise that passed every check. Returns how many distinct
    revolutions were matched."""
    grids = [expected_grid(rev, N) for rev in fake.sent]
    matched = set()
    wrong = 0
    for msg in scans:
        assert msg.num_ranges == N and msg.valid
        assert msg.angle_min == pytest.approx(-math.pi)
        assert msg.angle_increment == pytest.approx(INC)
        got = np.asarray(msg.ranges)
        returns = got > 0
        misses = [
            np.count_nonzero(~np.isclose(got[returns], g[returns], rtol=1e-6, atol=0))
            for g, _ in grids
        ]
        k = int(np.argmin(misses))
        wrong += misses[k]
        assert misses[k] <= 2, "a published scan is not one revolution the fake sent"
        assert np.count_nonzero(got) >= min_kept * np.count_nonzero(grids[k][0])
        matched.add(k)
        _, beams = grids[k]
        sent_ccw = np.array([-math.radians(m.angle_deg) for m in fake.sent[k].nodes])
        centre = -math.pi + beams * INC
        err = np.abs((sent_ccw - centre + math.pi) % (2 * math.pi) - math.pi)
        assert err.max() <= INC / 2 + 1e-9  # each return sits on the beam nearest its angle
    assert wrong <= junk
    return len(matched)


def test_driver_publishes_the_fakes_revolutions_through_garbage_silence_and_unplug(
    tmp_path, test_lcm_url
):
    fake = FakeRplidar(tmp_path / "ttyUSB0", wall_ranges_mm, seed=5)
    fake.garbage = 0.02  # a burst of line noise after 2 % of the nodes
    fake.plug()
    bus = Bus(test_lcm_url, CHANNELS)
    proc = start_driver("apps.rplidar", "--port", str(fake.link), url=test_lcm_url)
    try:
        scans = bus.heard["lidar_scan"]
        assert bus.pump(15, lambda: len(scans) >= 20), "no scans"
        bus.pump(1.2)  # a heartbeat after them
        with fake.lock:
            garbage, bursts = fake.garbage_sent, fake.garbage_bursts
        state, _, detail = bus.status("rplidar")
        assert state == 1 and detail["health"] == "good" and detail["serial"] == fake.info.serial
        # Each burst is counted, and so are the nodes it cost (5 bytes each); the latest bursts
        # may still be in flight when the heartbeat was sent.
        assert garbage > 50 and detail["bad_bytes"] <= garbage + 5 * rp.CONFIRM * bursts
        assert detail["bad_bytes"] >= 0.9 * garbage

        fake.silent = True  # the device stops talking: the driver says so and reconnects
        assert bus.pump(5, lambda: bus.status("rplidar")[0] == 3)
        assert "silent for 1.0 s" in bus.status("rplidar")[1]
        fake.silent = False
        n = len(scans)
        assert bus.pump(8, lambda: len(scans) >= n + 10), "no scans after the silence"

        fake.unplug()
        assert bus.pump(5, lambda: bus.status("rplidar")[0] == 3)
        bus.pump(0.3)  # what was already on its way
        assert "rplidar" in bus.status("rplidar")[1] and str(fake.link) in bus.status("rplidar")[1]
        n = len(scans)
        bus.pump(1.5)
        assert len(scans) == n  # nothing while unplugged
        fake.plug()
        assert bus.pump(10, lambda: len(scans) >= n + 10), "no scans after replugging"
        bus.pump(1.2)
        state, _, detail = bus.status("rplidar")
        assert state == 1 and detail["reconnects"] >= 2 and detail["opens"] >= 3
    finally:
        code, _, err = stop(proc)
        fake.unplug()
    assert code == 0, err
    # A window of noise that checks and fits the angle sequence cannot be told from a node:
    # about one burst in 1,800 leaves a wrong range on one beam (1 in 100 allowed here).
    assert _check_scans(fake, scans, min_kept=0.9, junk=fake.garbage_bursts // 100) == len(scans)
    stamps = [m.utime for m in scans]
    assert np.all(np.diff(stamps) > 0)
    periods = np.diff(stamps[:15]) * 1e-6
    assert np.median(periods) == pytest.approx(0.1, abs=0.02)  # the fake spins at 10 Hz


def test_health_error_resets_the_device_then_scans(tmp_path, test_lcm_url):
    fake = FakeRplidar(tmp_path / "ttyUSB0", wall_ranges_mm)
    fake.health = (rp.HEALTH_ERROR, 0x0004)  # cleared by the RESET the driver must send
    fake.plug()
    bus = Bus(test_lcm_url, CHANNELS)
    proc = start_driver("apps.rplidar", "--port", str(fake.link), url=test_lcm_url)
    try:
        assert bus.pump(15, lambda: len(bus.heard["lidar_scan"]) >= 5)
        bus.pump(1.2)
    finally:
        code, out, _ = stop(proc)
        fake.unplug()
    assert fake.requests[:4] == [rp.CMD_STOP, rp.CMD_GET_HEALTH, rp.CMD_RESET, rp.CMD_GET_HEALTH]
    state, _, detail = bus.status("rplidar")
    assert detail["health_errors"] == 1 and detail["health"] == "good" and state in (1, 4)
    assert code == 0 and "ready" in out
    _check_scans(fake, bus.heard["lidar_scan"])


def test_a_health_warning_scans_but_reports_degraded(tmp_path, test_lcm_url):
    fake = FakeRplidar(tmp_path / "ttyUSB0", wall_ranges_mm)
    fake.health = (rp.HEALTH_WARNING, 0x8001)
    fake.plug()
    bus = Bus(test_lcm_url, CHANNELS)
    proc = start_driver("apps.rplidar", "--port", str(fake.link), url=test_lcm_url)
    try:
        assert bus.pump(15, lambda: len(bus.heard["lidar_scan"]) >= 3)
        assert bus.pump(3, lambda: bus.heard["status_rplidar"][-1].state == 2)
    finally:
        stop(proc)
        fake.unplug()
    _, error, detail = bus.status("rplidar")
    assert detail["health"] == "warning" and "health warning (code 0x8001)" in error
    assert rp.CMD_RESET not in fake.requests


def test_a_lasting_health_error_is_a_one_line_start_up_error(tmp_path, test_lcm_url):
    fake = FakeRplidar(tmp_path / "ttyUSB0", wall_ranges_mm)
    fake.health, fake.sticky_health = (rp.HEALTH_ERROR, 0x0004), True
    fake.plug()
    proc = start_driver(
        "apps.rplidar", "--port", str(fake.link), "--startup-timeout", "3", url=test_lcm_url
    )
    try:
        code, _, err = stop(wait(proc, 20))
    finally:
        fake.unplug()
    assert code == 2
    assert err.strip().splitlines() == [
        f"error: rplidar {fake.link}: health error (code 0x0004); resetting the device"
    ]
    assert fake.requests.count(rp.CMD_RESET) >= 2  # it kept trying


def test_missing_device_and_wrong_protocol_are_one_line_errors(tmp_path, test_lcm_url):
    missing = tmp_path / "ttyUSB9"
    proc = start_driver("apps.rplidar", "--port", str(missing), url=test_lcm_url)
    code, _, err = stop(wait(proc, 20))
    assert code == 2
    assert err.strip().splitlines() == [
        f"error: rplidar {missing}: cannot open: No such file or directory"
    ]
    other = FakeGimbalLeash(tmp_path / "ttyACM0")  # another device on the port
    other.plug()
    try:
        proc = start_driver("apps.rplidar", "--port", str(other.link), url=test_lcm_url)
        code, _, err = stop(wait(proc, 20))
    finally:
        other.unplug()
    assert code == 2
    (line,) = err.strip().splitlines()
    assert line.startswith(f"error: rplidar {other.link}: no RPLIDAR answer to GET_HEALTH")
    assert "not an RPLIDAR" in line

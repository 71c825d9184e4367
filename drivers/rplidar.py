"""The RPLIDAR driver: speaks the protocol of `drivers.rplidar_protocol` over a serial port and
publishes each full revolution as `lidar_scan_lcmt` on `lidar_scan`, exactly like the sim
(`num_beams` beams from -pi counter-clockwise, 0 = no return), time-stamped when the
revolution completes.

Handshake on every (re)open, without blocking the process loop: STOP, let in-flight bytes
drain and flush them, GET_HEALTH (an error: RESET, wait for the reboot, ask again), GET_INFO,
start the motor (the A1's USB adapter drives it from DTR, low = spinning), SCAN. Then nodes
stream in; a device that falls silent, a read error (unplug) or an answer that is not the
RPLIDAR's closes the port, and it is reopened after `retry_s`.
"""

from __future__ import annotations

import contextlib
import math

import serial

from drivers.config import RplidarConfig
from drivers.rplidar_protocol import (
    CMD_GET_HEALTH,
    CMD_GET_INFO,
    CMD_RESET,
    CMD_SCAN,
    CMD_STOP,
    HEALTH_DESCRIPTOR,
    HEALTH_ERROR,
    HEALTH_WARNING,
    INFO_DESCRIPTOR,
    SCAN_DESCRIPTOR,
    Descriptor,
    DeviceHealth,
    DeviceInfo,
    Measurement,
    ResponseStream,
    request,
)
from drivers.scan_assembly import Revolution, RevolutionAssembler
from drivers.serial_driver import SerialDriver
from lcmtypes.lidar_scan_lcmt import lidar_scan_lcmt
from runtime.node import NodeState

STOP_DRAIN_S = 0.05  # after STOP, bytes already on the wire still arrive [s]

# Handshake steps.
DRAINING, HEALTH, RESETTING, INFO, STARTING, SCANNING = (
    "draining",
    "health",
    "resetting",
    "info",
    "starting",
    "scanning",
)
EXPECTED = {HEALTH: HEALTH_DESCRIPTOR, INFO: INFO_DESCRIPTOR, STARTING: SCAN_DESCRIPTOR}
ASKED = {HEALTH: "GET_HEALTH", INFO: "GET_INFO", STARTING: "SCAN"}


class RplidarNode(SerialDriver):
    def __init__(self, cfg: RplidarConfig) -> None:
        super().__init__("rplidar", cfg)
        self.cfg = cfg
        self.stream = ResponseStream()
        self.assembler = RevolutionAssembler(cfg.num_beams, cfg.range_min, cfg.range_max)
        self.step = DRAINING
        self._deadline = 0
        self._bad_at_ask = 0
        self.info: DeviceInfo | None = None
        self.health: DeviceHealth | None = None
        self.health_errors = 0
        self.scans = 0
        self.last_scan: Revolution | None = None
        self._scan_times: list[int] = []

    @property
    def ready(self) -> bool:
        return self.port is not None and self.step == SCANNING

    # --- life cycle --------------------------------------------------------------------------
    def on_open(self, now: int) -> None:
        self.send(request(CMD_STOP))
        self._goto(DRAINING, now, STOP_DRAIN_S)

    def on_close(self) -> None:
        self.stream.reset()
        self.assembler.reset()
        self.step = DRAINING

    def on_stop(self) -> None:
        if self.port is not None:
            self.send(request(CMD_STOP))
            self._motor(spinning=False)
        super().on_stop()

    def _goto(self, step: str, now: int, timeout_s: float) -> None:
        self.step = step
        self._deadline = now + round(timeout_s * 1e6)

    def _ask(self, cmd: int, step: str, now: int) -> None:
        self._bad_at_ask = self.stream.bad_bytes
        self.send(request(cmd))
        self._goto(step, now, self.cfg.response_timeout_s)

    def _flush(self) -> None:
        if self.port is not None:
            with contextlib.suppress(serial.SerialException, OSError):
                self.port.reset_input_buffer()
        self.stream.reset()

    def _motor(self, *, spinning: bool) -> None:
        if not self.cfg.motor_dtr or self.port is None:
            return
        # A port without modem lines (a pseudo-terminal, some adapters) refuses the ioctl;
        # the motor is then not ours to drive.
        with contextlib.suppress(serial.SerialException, OSError):
            self.port.dtr = not spinning

    # --- bytes in ------------------------------------------------------------------------------
    def on_data(self, data: bytes, now: int) -> None:
        if self.step in (DRAINING, RESETTING):
            if now >= self._deadline:
                self._flush()
                self._ask(CMD_GET_HEALTH, HEALTH, now)
            return
        for event in self.stream.feed(data):
            if self.port is None:
                return
            if isinstance(event, Measurement):
                self._on_measurement(event, now)
            elif isinstance(event, Descriptor):
                self._on_descriptor(event, now)
            else:
                self._on_response(*event, now)
        if self.port is not None and self.step in EXPECTED and now >= self._deadline:
            got = self.stream.bad_bytes - self._bad_at_ask
            self.fail(
                f"no RPLIDAR answer to {ASKED[self.step]} within "
                f"{self.cfg.response_timeout_s:g} s ({got} unrecognised bytes): "
                f"not an RPLIDAR, or not at {self.baud} baud?"
            )

    def _on_descriptor(self, d: Descriptor, now: int) -> None:
        expected = EXPECTED.get(self.step)
        if d != expected:
            self.fail(
                f"unexpected answer to {ASKED.get(self.step, 'nothing')}: {d} (wrong protocol?)"
            )
        elif self.step == STARTING:
            self.step = SCANNING

    def _on_response(self, d: Descriptor, payload: bytes, now: int) -> None:
        if self.step == HEALTH:
            self.health = DeviceHealth.decode(payload)
            if self.health.status == HEALTH_ERROR:
                self.health_errors += 1
                self.problem = (
                    f"{self.label()}: health error (code 0x{self.health.error_code:04X}); "
                    "resetting the device"
                )
                self.last_error = self.problem
                self.send(request(CMD_RESET))
                self._goto(RESETTING, now, self.cfg.reset_wait_s)
                return
            if self.health.status == HEALTH_WARNING:
                self.last_error = (
                    f"{self.label()}: health warning (code 0x{self.health.error_code:04X})"
                )
            self._ask(CMD_GET_INFO, INFO, now)
        elif self.step == INFO:
            self.info = DeviceInfo.decode(payload)
            self._motor(spinning=True)
            self._ask(CMD_SCAN, STARTING, now)

    def _on_measurement(self, m: Measurement, now: int) -> None:
        rev = self.assembler.add(m)
        if rev is not None:
            self._publish(rev, now)

    # --- output ------------------------------------------------------------------------------
    def _publish(self, rev: Revolution, now: int) -> None:
        msg = lidar_scan_lcmt()
        msg.utime = now
        msg.angle_min = self.assembler.angle_min
        msg.angle_increment = self.assembler.increment
        msg.range_min, msg.range_max = self.cfg.range_min, self.cfg.range_max
        msg.num_ranges = len(rev.ranges)
        msg.ranges = rev.ranges.tolist()
        msg.valid = True
        self.publish("lidar_scan", msg)
        self.scans += 1
        self.last_scan = rev
        self._scan_times.append(now)
        del self._scan_times[:-11]

    def state(self) -> int:
        base = super().state()
        warned = self.health is not None and self.health.status == HEALTH_WARNING
        return NodeState.DEGRADED if base == NodeState.RUNNING and warned else base

    def scan_rate_hz(self) -> float:
        t = self._scan_times
        return 0.0 if len(t) < 2 else (len(t) - 1) / ((t[-1] - t[0]) * 1e-6)

    def status_detail(self) -> dict:
        info = self.info
        health = self.health
        rev = self.last_scan
        return {
            **super().status_detail(),
            "step": self.step,
            "model": None if info is None else info.model,
            "firmware": None if info is None else "{}.{:02d}".format(*info.firmware),
            "hardware": None if info is None else info.hardware,
            "serial": None if info is None else info.serial,
            "health": None if health is None else health.name,
            "health_errors": self.health_errors,
            "scans": self.scans,
            "scan_rate_hz": round(self.scan_rate_hz(), 2),
            "nodes": self.stream.nodes,
            "bad_bytes": self.stream.bad_bytes,
            "missed_start_flags": self.assembler.missed_start_flags,
            "samples_per_scan": None if rev is None else rev.samples,
            "returns_per_scan": None if rev is None else rev.valid,
            "beam_spacing_deg": round(math.degrees(self.assembler.increment), 3),
        }

"""The gimbal + leash load-cell driver: the host end of `drivers.gimbal_leash_protocol`.

It forwards `gimbal_command` to the board as `$G` set-points (clamped to the gimbal's limits)
and publishes the board's readings like the sim: `$A` as `gimbal_state`, `$L` as
`leash_tension` in newtons through the calibration (`TensionCalibration`, measured with
`python -m apps.gimbal_leash --calibrate`). Readings are time-stamped on arrival.

On open it asks `$Q` until the board says hello (an Arduino reboots when its port opens); a
board that never says hello, or says it is something else, is the wrong device. A board fault
(`$E`) is shown in the heartbeat and makes tension readings invalid until good ones return.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import serial

from drivers import DeviceError
from drivers import gimbal_leash_protocol as glp
from drivers.config import GimbalLeashConfig, TensionCalibration
from drivers.serial_driver import SerialDriver
from lcmtypes.gimbal_command_lcmt import gimbal_command_lcmt
from lcmtypes.gimbal_state_lcmt import gimbal_state_lcmt
from lcmtypes.leash_tension_lcmt import leash_tension_lcmt
from runtime.input_bounds import gimbal_angles_check
from runtime.node import NodeState

HELLO_REPEAT_S = 0.5  # ask `$Q` again this often until the board answers [s]


class GimbalLeashNode(SerialDriver):
    def __init__(self, cfg: GimbalLeashConfig) -> None:
        super().__init__("gimbal_leash", cfg)
        self.cfg = cfg
        self.lines = glp.LineStream()
        self.version: int | None = None  # the board's protocol version, once it said hello
        self._hello_deadline = 0
        self._next_query = 0
        self._lines_at_open = 0
        self.board_fault = ""
        self.counts = {"gimbal_state": 0, "leash_tension": 0, "commands": 0, "faults": 0}
        self.last_counts: int | None = None
        self.subscribe("gimbal_command", self.on_gimbal_command, check=gimbal_angles_check)

    @property
    def ready(self) -> bool:
        return self.port is not None and self.version is not None

    # --- life cycle --------------------------------------------------------------------------
    def on_open(self, now: int) -> None:
        self.version = None
        self._hello_deadline = now + round(self.cfg.hello_timeout_s * 1e6)
        self._next_query = now
        self._lines_at_open = self.lines.sentences + self.lines.bad_lines

    def on_close(self) -> None:
        self.lines.reset()
        self.version = None

    # --- commands out --------------------------------------------------------------------------
    def on_gimbal_command(self, msg: gimbal_command_lcmt) -> None:
        if not msg.valid or not self.ready:
            return
        c = self.cfg
        pan = min(max(msg.pan, c.pan_min), c.pan_max)
        tilt = min(max(msg.tilt, c.tilt_min), c.tilt_max)
        self.send(glp.encode("G", round(pan * 1000), round(tilt * 1000)))
        self.counts["commands"] += 1

    # --- readings in ---------------------------------------------------------------------------
    def on_data(self, data: bytes, now: int) -> None:
        for kind, fields in self.lines.feed(data):
            if self.port is None:
                return
            try:
                self._sentence(kind, fields, now)
            except (ValueError, IndexError):
                self.lines.bad_lines += 1
                self.lines.last_problem = f"malformed ${kind}: {fields}"
        if self.port is None or self.ready:
            return
        if now >= self._hello_deadline:
            heard = self.lines.sentences + self.lines.bad_lines - self._lines_at_open
            self.fail(
                f"no '${glp.DEVICE_NAME}' hello within {self.cfg.hello_timeout_s:g} s "
                f"({heard} lines, {self.lines.bad_bytes} stray bytes): not the gimbal/leash "
                f"board, or not at {self.baud} baud?"
            )
        elif now >= self._next_query:
            self.send(glp.encode("Q"))
            self._next_query = now + round(HELLO_REPEAT_S * 1e6)

    def _sentence(self, kind: str, fields: list[str], now: int) -> None:
        if kind == "I":
            if fields[0] != glp.DEVICE_NAME:
                self.fail(f"the board says it is {fields[0]!r}, not {glp.DEVICE_NAME!r}")
                return
            self.version = int(fields[1])
        elif not self.ready:
            return  # readings before the hello: the board is not known yet
        elif kind == "A":
            msg = gimbal_state_lcmt()
            msg.utime = now
            msg.pan, msg.tilt = int(fields[1]) / 1000.0, int(fields[2]) / 1000.0
            msg.valid = True
            self.publish("gimbal_state", msg)
            self.counts["gimbal_state"] += 1
        elif kind == "L":
            self.last_counts = int(fields[1])
            if self.board_fault.startswith(f"{glp.ERROR_LOAD_CELL}:"):
                self.board_fault = ""  # readings again: the load cell is back
            self._publish_tension(self.cfg.tension.newtons(self.last_counts), True, now)
        elif kind == "E":
            self.counts["faults"] += 1
            self.board_fault = f"{fields[0]}: {','.join(fields[1:])}"
            self.last_error = f"{self.label()}: board fault {self.board_fault}"
            if int(fields[0]) == glp.ERROR_LOAD_CELL:
                self._publish_tension(0.0, False, now)

    def _publish_tension(self, newtons: float, valid: bool, now: int) -> None:
        msg = leash_tension_lcmt()
        msg.utime = now
        msg.tension = newtons if math.isfinite(newtons) else 0.0
        msg.valid = valid and math.isfinite(newtons)
        self.publish("leash_tension", msg)
        self.counts["leash_tension"] += 1

    # --- health --------------------------------------------------------------------------------
    def state(self) -> int:
        base = super().state()
        return NodeState.DEGRADED if base == NodeState.RUNNING and self.board_fault else base

    def status_detail(self) -> dict:
        return {
            **super().status_detail(),
            "version": self.version,
            "board_fault": self.board_fault,
            "sentences": self.lines.sentences,
            "bad_lines": self.lines.bad_lines,
            "bad_bytes": self.lines.bad_bytes,
            "last_line_problem": self.lines.last_problem,
            "raw_counts": self.last_counts,
            **self.counts,
        }


# --- calibration ------------------------------------------------------------------------------
def two_point(zero_counts: float, load_counts: float, load_newtons: float) -> TensionCalibration:
    """Tare (the unloaded reading) and scale from one known load."""
    if load_newtons <= 0:
        raise DeviceError(f"the known load must be positive, got {load_newtons} N")
    if abs(load_counts - zero_counts) < 1.0:
        raise DeviceError(
            f"the reading did not change under {load_newtons:g} N "
            f"({zero_counts:.0f} -> {load_counts:.0f} counts): is the load cell wired?"
        )
    return TensionCalibration(zero_counts, load_newtons / (load_counts - zero_counts))


def read_counts(port: serial.Serial, seconds: float, label: str) -> list[int]:
    """Raw `$L` readings heard on an open port for `seconds` (wall clock: a user procedure)."""
    lines = glp.LineStream()
    out: list[int] = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        for kind, fields in lines.feed(port.read(4096)):
            if kind == "L" and len(fields) == 2:
                out.append(int(fields[1]))
        time.sleep(0.01)
    if not out:
        raise DeviceError(f"{label}: no load-cell readings in {seconds:g} s")
    return out


def calibrate(
    cfg: GimbalLeashConfig,
    load_newtons: float,
    prompt: Callable[[str], object],
    *,
    average_s: float = 2.0,
    boot_s: float = 2.0,
) -> TensionCalibration:
    """Interactive two-point calibration: unloaded (tare), then a known load."""
    label = f"gimbal_leash {cfg.port}"
    try:
        port = serial.Serial(cfg.port, cfg.baud, timeout=0)
    except (serial.SerialException, OSError) as exc:
        raise DeviceError(f"{label}: cannot open: {exc}") from None
    try:
        time.sleep(boot_s)  # the board reboots when its port opens
        prompt("Unload the leash (nothing pulling on the load cell), then press Enter: ")
        port.reset_input_buffer()
        zero = read_counts(port, average_s, label)
        prompt(f"Apply a known load of {load_newtons:g} N along the leash, then press Enter: ")
        port.reset_input_buffer()
        load = read_counts(port, average_s, label)
    finally:
        port.close()
    return two_point(sum(zero) / len(zero), sum(load) / len(load), load_newtons)

"""What the serial drivers share: a non-blocking pyserial port polled by a periodic task, and
the life cycle around it — open, lose (read/write error, unplug, a silent device, a protocol
fault), close, wait, reopen — with the reason in the heartbeat.

A driver process starts with `start_or_fail`: a missing device or a device that does not speak
the protocol is a user's mistake at start-up and ends the process with one line naming the
device; once the driver has run, every fault is retried (the cable may come back).
"""

from __future__ import annotations

import contextlib
import os
import time
from typing import Protocol

import serial

from drivers import DeviceError
from runtime.node import Node, NodeState

STARTUP_POLL_S = 0.005  # [s]


class SerialConfig(Protocol):
    """What every serial driver's configuration holds (`drivers.config`)."""

    port: str
    baud: int
    poll_hz: float  # [Hz]
    retry_s: float  # [s]
    silent_timeout_s: float  # [s]


class SerialDriver(Node):
    """Base of a driver on a serial port. Subclasses implement `on_open`, `on_data` and
    `ready`; they call `send` and `fail`."""

    main_task = "poll"

    def __init__(self, name: str, cfg: SerialConfig) -> None:
        super().__init__(name)
        self.port_path = cfg.port
        self.baud = cfg.baud
        self.retry_utime = round(cfg.retry_s * 1e6)
        self.silent_utime = round(cfg.silent_timeout_s * 1e6)
        self.port: serial.Serial | None = None
        self.problem = ""  # why the device is not delivering, "" when it is
        self.first_failure = ""  # the first problem before the device was ever ready
        self.ever_ready = False
        self.opens = 0
        self.reconnects = 0
        self.bytes_in = 0
        self._next_open = 0
        self._last_rx = 0
        self.every(cfg.poll_hz, self.poll, name="poll")

    # --- for subclasses --------------------------------------------------------------------
    @property
    def ready(self) -> bool:
        """The device delivers data (handshake done)."""
        raise NotImplementedError

    @property
    def watch_silence(self) -> bool:
        """Silence for `silent_timeout_s` counts as a fault (only once data should flow)."""
        return self.ready

    def on_open(self, now: int) -> None:
        """The port was just opened: start the handshake."""

    def on_data(self, data: bytes, now: int) -> None:
        """Bytes arrived (possibly none: use it for timeouts)."""

    def on_close(self) -> None:
        """The port was closed: forget partial input."""

    def label(self) -> str:
        return f"{self.name} {self.port_path}"

    def send(self, data: bytes) -> None:
        if self.port is None:
            return
        try:
            self.port.write(data)
        except (serial.SerialException, OSError) as exc:
            self.fail(f"write failed: {exc}")

    def fail(self, why: str) -> None:
        """Close the port and try again after `retry_s`."""
        self.problem = f"{self.label()}: {why}"
        self.last_error = self.problem
        if not self.ever_ready and not self.first_failure:
            self.first_failure = self.problem
        if self.port is not None:
            self._close()
            self.reconnects += 1
        self._next_open = self.now_utime() + self.retry_utime

    # --- the periodic task -----------------------------------------------------------------
    def poll(self) -> None:
        now = self.now_utime()
        if self.port is None:
            if now >= self._next_open:
                self._open(now)
            return
        try:
            data = self.port.read(65536)
        except (serial.SerialException, OSError) as exc:
            self.fail(f"device lost: {exc}")
            return
        if data:
            self.bytes_in += len(data)
            self._last_rx = now
        self.on_data(data, now)
        if self.ready:
            if not self.ever_ready or self.problem:
                self.problem = ""
            self.ever_ready = True
        if self.port is not None and self.watch_silence and now - self._last_rx > self.silent_utime:
            self.fail(f"silent for {self.silent_utime * 1e-6:.1f} s")

    def _open(self, now: int) -> None:
        try:
            self.port = serial.Serial(self.port_path, self.baud, timeout=0, write_timeout=0.5)
        except (serial.SerialException, OSError, ValueError) as exc:
            code = getattr(exc, "errno", None)  # pyserial keeps the OS's errno
            self.fail(f"cannot open: {os.strerror(code) if isinstance(code, int) else exc}")
            return
        self.opens += 1
        self._last_rx = now
        self.problem = ""
        self.on_open(now)

    def _close(self) -> None:
        port, self.port = self.port, None
        self.on_close()
        with contextlib.suppress(serial.SerialException, OSError):  # the device is gone already
            port.close()

    # --- runtime hooks and health ------------------------------------------------------------
    def on_stop(self) -> None:
        if self.port is not None:
            self._close()

    def state(self) -> int:
        if self.problem:
            return NodeState.ERROR
        return NodeState.RUNNING if self.ready else NodeState.STARTING

    def status_detail(self) -> dict:
        return {
            "port": self.port_path,
            "connected": self.port is not None,
            "ready": self.ready,
            "problem": self.problem,
            "opens": self.opens,
            "reconnects": self.reconnects,
            "bytes_in": self.bytes_in,
        }


def start_or_fail(driver: SerialDriver, timeout_s: float) -> None:
    """Poll `driver` (already attached to its runtime) until its device is ready; raise
    `DeviceError` with the driver's own one-line reason if it fails or stays silent."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        driver.poll()
        if driver.ready:
            return
        if driver.first_failure:
            raise DeviceError(driver.first_failure)
        time.sleep(STARTUP_POLL_S)
    raise DeviceError(driver.problem or f"{driver.label()}: not ready within {timeout_s:g} s")

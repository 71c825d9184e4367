"""Faithful fake devices on pseudo-terminals, for the serial drivers' tests: an RPLIDAR A1 and
the gimbal/leash microcontroller. Each speaks the documented bytes (`drivers.rplidar_protocol`,
`drivers.gimbal_leash_protocol`) from its own thread on the pty's master side and is reached
through a symlink, the way udev's `/dev/serial/by-id/...` links reach a USB adapter: `unplug`
closes the pty and removes the link (the driver's reads fail, its reopen finds nothing),
`plug` makes a new pty and points the link at it.
"""

from __future__ import annotations

import math
import os
import pty
import select
import threading
import time
import tty
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from drivers import gimbal_leash_protocol as glp
from drivers import rplidar_protocol as rp

BOOT_BANNER = b"RP LIDAR System.\r\nFirmware Ver 1.29 - rtm, HW Ver 7\r\nModel: 18\r\n"


class PtyDevice:
    """A device at `link`: a thread serving the master side of a pty."""

    def __init__(self, link: Path) -> None:
        self.link = Path(link)
        self.master: int | None = None
        self.slave: int | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self.lock = threading.Lock()
        self.plugs = 0

    def plug(self) -> None:
        master, slave = pty.openpty()
        tty.setraw(slave)  # no echo, no line discipline: a plain byte pipe like a USB UART
        self.master, self.slave = master, slave
        name = os.ttyname(slave)
        tmp = self.link.with_suffix(".tmp")
        tmp.unlink(missing_ok=True)
        tmp.symlink_to(name)
        tmp.replace(self.link)
        self.plugs += 1
        self.on_plug()
        self._stop.clear()
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    def unplug(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0)
        self.link.unlink(missing_ok=True)
        for fd in (self.master, self.slave):
            if fd is not None:
                os.close(fd)
        self.master = self.slave = None

    def write(self, data: bytes) -> None:
        if self.master is not None and data:
            os.write(self.master, data)

    def _serve(self) -> None:
        while not self._stop.is_set():
            readable, _, _ = select.select([self.master], [], [], self.tick_s)
            if readable:
                try:
                    data = os.read(self.master, 4096)
                except OSError:
                    data = b""
                with self.lock:
                    self.on_bytes(data)
            with self.lock:
                self.on_tick(time.monotonic())

    tick_s = 0.005

    def on_plug(self) -> None: ...

    def on_bytes(self, data: bytes) -> None: ...

    def on_tick(self, now: float) -> None: ...


@dataclass
class SentRevolution:
    nodes: list[rp.Measurement] = field(default_factory=list)


class FakeRplidar(PtyDevice):
    """An RPLIDAR A1: answers STOP, RESET (reboots, prints its banner), GET_INFO, GET_HEALTH
    and SCAN, and streams revolutions of `samples` measurement nodes at `rev_hz`, written in
    chunks of random length (so nodes split across reads). `ranges_mm(k, angles_deg)` gives
    revolution k's distances (0 = no return). Knobs: `health` (status, code) answered until
    the next RESET clears it (`sticky_health` keeps it), `garbage` (probability of a burst of
    random bytes between two nodes), `silent` (a hung device: sends nothing, answers nothing)."""

    def __init__(
        self,
        link: Path,
        ranges_mm: Callable[[int, np.ndarray], np.ndarray],
        *,
        samples: int = 360,
        rev_hz: float = 10.0,
        seed: int = 0,
    ) -> None:
        super().__init__(link)
        self.ranges_mm = ranges_mm
        self.samples = samples
        self.rev_hz = rev_hz
        self.rng = np.random.default_rng(seed)
        self.health = (rp.HEALTH_GOOD, 0)
        self.sticky_health = False
        self.garbage = 0.0
        self.garbage_sent = 0
        self.garbage_bursts = 0
        self.silent = False
        self.sent: list[SentRevolution] = []
        self.requests: list[int] = []
        self.info = rp.DeviceInfo(0x18, (1, 29), 7, "0123456789ABCDEF0123456789ABCDEF")

    def on_plug(self) -> None:
        self._rx = bytearray()
        self.scanning = False
        self._pending = bytearray()
        self._next_rev = 0.0

    def on_bytes(self, data: bytes) -> None:
        self._rx += data
        while len(self._rx) >= 2:
            if self._rx[0] != rp.SYNC:
                del self._rx[0]
                continue
            cmd = self._rx[1]
            del self._rx[:2]
            self.requests.append(cmd)
            self._command(cmd)

    def _command(self, cmd: int) -> None:
        if cmd == rp.CMD_STOP:
            self.scanning = False
            self._pending.clear()
        elif cmd == rp.CMD_RESET:
            self.scanning = False
            self._pending.clear()
            if not self.sticky_health:
                self.health = (rp.HEALTH_GOOD, 0)
            self.write(BOOT_BANNER)
        elif cmd == rp.CMD_GET_HEALTH:
            self.write(rp.HEALTH_DESCRIPTOR.encode() + rp.DeviceHealth(*self.health).encode())
        elif cmd == rp.CMD_GET_INFO:
            self.write(rp.INFO_DESCRIPTOR.encode() + self.info.encode())
        elif cmd == rp.CMD_SCAN:
            if self.health[0] == rp.HEALTH_ERROR:
                return  # a device in protection stop does not scan
            self.write(rp.SCAN_DESCRIPTOR.encode())
            self.scanning = True
            self._next_rev = time.monotonic()

    def _revolution(self) -> bytes:
        k = len(self.sent)
        jitter = self.rng.uniform(-0.3, 0.3, self.samples)
        angles = (np.arange(self.samples) + jitter) * (360.0 / self.samples) % 360.0
        dist = np.asarray(self.ranges_mm(k, angles), dtype=float)
        rev = SentRevolution()
        out = bytearray()
        for j, (a, d) in enumerate(zip(angles, dist, strict=True)):
            m = rp.Measurement(j == 0, 47 if d > 0 else 0, round(a * 64) % (360 * 64), round(d * 4))
            rev.nodes.append(m)
            out += m.encode()
            if self.garbage and self.rng.random() < self.garbage:
                junk = self.rng.integers(0, 256, int(self.rng.integers(1, 8)), dtype=np.uint8)
                self.garbage_sent += len(junk)
                self.garbage_bursts += 1
                out += junk.tobytes()
        self.sent.append(rev)
        return bytes(out)

    def write(self, data: bytes) -> None:
        if not self.silent:
            super().write(data)

    def on_tick(self, now: float) -> None:
        if not self.scanning or self.silent:
            self._next_rev = now
            return
        while now >= self._next_rev:
            self._pending += self._revolution()
            self._next_rev += 1.0 / self.rev_hz
        if self._pending:
            n = int(self.rng.integers(1, 400))  # random chunk: nodes split across reads
            self.write(bytes(self._pending[:n]))
            del self._pending[:n]


class FakeGimbalLeash(PtyDevice):
    """The microcontroller of `firmware/gimbal_leash/gimbal_leash.ino`: hello at boot and on
    `$Q`, follows `$G` at the servos' rate, reports `$A` (50 Hz) and `$L` raw load-cell counts
    (80 Hz). `force_n` is the leash load; counts = offset + force / scale + noise."""

    def __init__(self, link: Path, *, offset: float = 8_400.0, newtons_per_count: float = 0.01):
        super().__init__(link)
        self.offset, self.scale = offset, newtons_per_count
        self.force_n = 0.0
        self.noise_counts = 0.0
        self.rng = np.random.default_rng(1)
        self.pan = self.tilt = 0.0
        self.target = (0.0, 0.0)
        self.rate = 4.0  # [rad/s]
        self.commands: list[tuple[float, float]] = []
        self.silent = False
        self.corrupt_every = 0  # every n-th sentence gets a wrong checksum
        self.garbage = b""  # written once between two sentences
        self.boot_s = 0.2  # the board reboots when the port opens
        self.faults: list[tuple[int, str]] = []  # `$E` lines the board's loop sends next

    def on_plug(self) -> None:
        self._rx = bytearray()
        self._t0 = time.monotonic()
        self._booted = False
        self._last = self._t0
        self._next_a = self._next_l = self._t0 + self.boot_s
        self._count = 0

    def _send(self, kind: str, *fields: object) -> None:
        self._count += 1
        line = glp.encode(kind, *fields)
        if self.corrupt_every and self._count % self.corrupt_every == 0:
            line = line.replace(b"*", b"0*", 1)  # a flipped character: checksum fails
        if self.garbage:
            line, self.garbage = self.garbage + line, b""
        for i in range(0, len(line), 7):  # a sentence split across reads
            self.write(line[i : i + 7])

    def on_bytes(self, data: bytes) -> None:
        if not self._booted:
            return  # bytes sent during the boot loader are lost, as on an Arduino
        self._rx += data
        while b"\n" in self._rx:
            line, _, rest = bytes(self._rx).partition(b"\n")
            self._rx = bytearray(rest)
            try:
                kind, fields = glp.decode(line)
            except glp.SentenceError:
                continue
            if kind == "Q":
                self._send("I", glp.DEVICE_NAME, glp.PROTOCOL_VERSION)
            elif kind == "G":
                self.target = (int(fields[0]) / 1000.0, int(fields[1]) / 1000.0)
                self.commands.append(self.target)

    def on_tick(self, now: float) -> None:
        ms = int((now - self._t0) * 1000)
        if not self._booted:
            if now - self._t0 < self.boot_s:
                return
            self._booted = True
            self._send("I", glp.DEVICE_NAME, glp.PROTOCOL_VERSION)
        dt, self._last = now - self._last, now
        step = self.rate * dt
        self.pan += max(-step, min(step, self.target[0] - self.pan))
        self.tilt += max(-step, min(step, self.target[1] - self.tilt))
        if self.silent:
            return
        while self.faults:  # from the board's own loop: a line is never split by another
            self._send("E", *self.faults.pop(0))
        if now >= self._next_a:
            self._next_a += 0.02
            self._send("A", ms, round(self.pan * 1000), round(self.tilt * 1000))
        if now >= self._next_l:
            self._next_l += 0.0125
            noise = self.rng.standard_normal() * self.noise_counts
            counts = round(self.offset + self.force_n / self.scale + noise)
            self._send("L", ms, counts)


def wall_ranges_mm(k: int, angles_deg: np.ndarray) -> np.ndarray:
    """A recognisable test pattern: revolution k is k mm farther, some beams without return."""
    d = 1500.0 + 700.0 * np.sin(np.radians(angles_deg) * 3) + k
    d[(np.floor(angles_deg) % 37) == 0] = 0.0
    return d


def expected_grid(rev: SentRevolution, num_beams: int) -> tuple[np.ndarray, np.ndarray]:
    """What the driver should publish for `rev`: ranges [m] per beam and each node's beam."""
    inc = 2 * math.pi / num_beams
    out = np.zeros(num_beams)
    beams = []
    for m in rev.nodes:
        ccw = -math.radians(m.angle_deg)
        b = round((ccw + math.pi) / inc) % num_beams
        beams.append(b)
        if m.distance_q2:
            out[b] = m.distance_m
    return out, np.asarray(beams)

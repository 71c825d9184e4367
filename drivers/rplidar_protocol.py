"""The RPLIDAR A1/A2 serial protocol (Slamtec's "RPLIDAR Interface Protocol"; the constants and
layouts are those of the rplidar SDK's `rplidar_cmd.h` / `sl_lidar_cmd.h`), without any I/O.

Requests, host -> device: `A5 CMD` (requests with a payload, not needed here, add a size and an
XOR checksum of every byte before it). Used here: SCAN `A5 20`, STOP `A5 25`, RESET `A5 40`,
GET_INFO `A5 50`, GET_HEALTH `A5 52`. STOP and RESET get no answer.

Responses, device -> host: a 7-byte descriptor `A5 5A` + u32 little-endian (bits 0-29 the
length of one response, bits 30-31 the send mode: 0 one response, 1 a stream of them) + a type
byte, then the data:
    GET_INFO   -> `A5 5A 14 00 00 00 04` + model, firmware minor, major, hardware, serial[16]
    GET_HEALTH -> `A5 5A 03 00 00 00 06` + status (0 good, 1 warning, 2 error), error code u16
    SCAN       -> `A5 5A 05 00 00 40 81` + 5-byte measurement nodes until STOP:
        byte 0: bit 0 start flag S (the first node of a new revolution), bit 1 its inverse !S,
                bits 2-7 quality
        byte 1: bit 0 check bit C (always 1), bits 1-7 angle_q6 bits 0-6
        byte 2: angle_q6 bits 7-14          angle = angle_q6 / 64 [deg], clockwise seen from above
        bytes 3-4: distance_q2 (u16 LE)     distance = distance_q2 / 4 [mm], 0 = no measurement

The node stream has no checksum, only S != !S and C = 1, which one window of random line noise
passes about one time in five; the SDK accepts any window that passes them. `ResponseStream`
also uses what the device guarantees about the sequence: the head turns steadily, so each
node's angle lies a little ahead of the previous one (`STEP_PER_NODE_DEG`), and a start flag comes
with an angle near 0. A window is accepted as a node only when it checks, follows the previous
node, and the `CONFIRM` windows right after it check and follow it in turn (one more after a
long loss of sync, when the previous angle is stale). A rejected window costs one byte, counted
in `bad_bytes`, and decoding resumes at the next byte. A window of noise passes the checks and
the angle bounds about once in 300, so noise rarely decodes as a node: only a window that ends
right where a real node begins can be confirmed (by the real nodes after it); with random
bursts of 1-7 bytes that happened 4 times in 7,051 bursts. The price is that the `CONFIRM`
nodes just before a burst are dropped with it (their beams read "no return" rather than a
made-up range).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

SYNC = 0xA5
ANSWER_SYNC = 0x5A
CMD_SCAN = 0x20
CMD_STOP = 0x25
CMD_RESET = 0x40
CMD_GET_INFO = 0x50
CMD_GET_HEALTH = 0x52

TYPE_INFO = 0x04
TYPE_HEALTH = 0x06
TYPE_MEASUREMENT = 0x81

MODE_SINGLE = 0
MODE_MULTIPLE = 1

DESCRIPTOR_LEN = 7
NODE_LEN = 5
INFO_LEN = 20
HEALTH_LEN = 3
MAX_ANGLE_Q6 = 360 * 64  # angle_q6 is below this in every valid node

HEALTH_GOOD, HEALTH_WARNING, HEALTH_ERROR = 0, 1, 2
HEALTH_NAMES = {HEALTH_GOOD: "good", HEALTH_WARNING: "warning", HEALTH_ERROR: "error"}

# A1/A2 standard scans sample every 0.5-2 deg.
STEP_PER_NODE_DEG = 2.5  # a node's angle lies at most this far ahead of the previous one,
#                          times the nodes' worth of bytes skipped in between, plus one [deg]
MAX_BACK_DEG = 2.0  # ... or at most this far behind it (measurement jitter) [deg]
CONFIRM = 2  # windows after a candidate that must check and follow it (3 when out of sync)
STALE_AFTER_BYTES = 50  # after this many skipped bytes the previous angle no longer binds


def request(cmd: int) -> bytes:
    """A request packet without payload (every request this driver sends)."""
    return bytes((SYNC, cmd))


@dataclass(frozen=True)
class Descriptor:
    length: int  # bytes of one response
    mode: int  # MODE_SINGLE or MODE_MULTIPLE
    dtype: int  # TYPE_*

    def encode(self) -> bytes:
        return bytes((SYNC, ANSWER_SYNC)) + struct.pack(
            "<IB", (self.length & 0x3FFFFFFF) | (self.mode << 30), self.dtype
        )

    @classmethod
    def decode(cls, data: bytes) -> Descriptor:
        if len(data) != DESCRIPTOR_LEN or data[0] != SYNC or data[1] != ANSWER_SYNC:
            raise ValueError(f"not a response descriptor: {data.hex(' ')}")
        word, dtype = struct.unpack("<IB", data[2:])
        return cls(word & 0x3FFFFFFF, word >> 30, dtype)


SCAN_DESCRIPTOR = Descriptor(NODE_LEN, MODE_MULTIPLE, TYPE_MEASUREMENT)
INFO_DESCRIPTOR = Descriptor(INFO_LEN, MODE_SINGLE, TYPE_INFO)
HEALTH_DESCRIPTOR = Descriptor(HEALTH_LEN, MODE_SINGLE, TYPE_HEALTH)


@dataclass(frozen=True)
class DeviceInfo:
    model: int
    firmware: tuple[int, int]  # (major, minor)
    hardware: int
    serial: str  # 32 hex digits

    def encode(self) -> bytes:
        major, minor = self.firmware
        return bytes((self.model, minor, major, self.hardware)) + bytes.fromhex(self.serial)

    @classmethod
    def decode(cls, data: bytes) -> DeviceInfo:
        if len(data) != INFO_LEN:
            raise ValueError(f"device info is {INFO_LEN} bytes, got {len(data)}")
        return cls(data[0], (data[2], data[1]), data[3], data[4:].hex().upper())


@dataclass(frozen=True)
class DeviceHealth:
    status: int  # HEALTH_*
    error_code: int

    def encode(self) -> bytes:
        return struct.pack("<BH", self.status, self.error_code)

    @classmethod
    def decode(cls, data: bytes) -> DeviceHealth:
        if len(data) != HEALTH_LEN:
            raise ValueError(f"device health is {HEALTH_LEN} bytes, got {len(data)}")
        return cls(*struct.unpack("<BH", data))

    @property
    def name(self) -> str:
        return HEALTH_NAMES.get(self.status, f"unknown status {self.status}")


@dataclass(frozen=True)
class Measurement:
    start: bool  # first node of a new revolution
    quality: int  # 0..63
    angle_q6: int  # clockwise angle [1/64 deg]
    distance_q2: int  # [1/4 mm], 0 = no measurement

    @property
    def angle_deg(self) -> float:
        return self.angle_q6 / 64.0

    @property
    def distance_m(self) -> float:
        return self.distance_q2 / 4000.0

    def encode(self) -> bytes:
        s = int(self.start)
        return struct.pack(
            "<BHH",
            (self.quality << 2) | ((1 - s) << 1) | s,
            (self.angle_q6 << 1) | 1,
            self.distance_q2,
        )


def node_checks(window: bytes | bytearray | memoryview) -> bool:
    """The node's own checks: S != !S, C = 1, and an angle below 360 deg."""
    b0, b1 = window[0], window[1]
    return bool(((b0 ^ (b0 >> 1)) & 1) and (b1 & 1) and node_angle_q6(window) < MAX_ANGLE_Q6)


def node_angle_q6(window: bytes | bytearray | memoryview) -> int:
    return (window[2] << 7) | (window[1] >> 1)


def _step_deg(angle_q6: int, previous_q6: int) -> float:
    half = MAX_ANGLE_Q6 // 2
    return ((angle_q6 - previous_q6 + half) % MAX_ANGLE_Q6 - half) / 64.0


def plausible(
    window: bytes | bytearray | memoryview, previous_q6: int | None, nodes_between: int = 0
) -> bool:
    """`window` checks as a node and may follow a node at `previous_q6` (None: any angle)
    after about `nodes_between` lost nodes."""
    if not node_checks(window):
        return False
    angle = node_angle_q6(window)
    if window[0] & 1 and not -MAX_BACK_DEG < _step_deg(angle, 0) < STEP_PER_NODE_DEG:
        return False  # a start flag away from 0 deg
    if previous_q6 is None:
        return True
    return -MAX_BACK_DEG < _step_deg(angle, previous_q6) < STEP_PER_NODE_DEG * (1 + nodes_between)


def decode_node(window: bytes | bytearray | memoryview) -> Measurement:
    b0, angle, dist = struct.unpack("<BHH", bytes(window[:NODE_LEN]))
    return Measurement(bool(b0 & 1), b0 >> 2, angle >> 1, dist)


class ResponseStream:
    """Incremental decoder of everything the device sends: descriptors, single responses and,
    after a SCAN descriptor, measurement nodes. Bytes may arrive split anywhere."""

    def __init__(self) -> None:
        self.bad_bytes = 0  # bytes skipped to find a descriptor or to resynchronise nodes
        self.nodes = 0
        self.reset()

    def reset(self) -> None:
        """Forget any partial response (after STOP, RESET or reopening the port)."""
        self._buf = bytearray()
        self._descriptor: Descriptor | None = None
        self._previous_q6: int | None = None  # angle of the last accepted node
        self._skipped = 0  # bytes skipped since it

    @property
    def streaming(self) -> bool:
        return self._descriptor is not None and self._descriptor.mode == MODE_MULTIPLE

    def feed(self, data: bytes) -> list[Descriptor | tuple[Descriptor, bytes] | Measurement]:
        """Decode `data`; returns descriptors, (descriptor, payload) pairs and measurements."""
        self._buf += data
        out: list[Descriptor | tuple[Descriptor, bytes] | Measurement] = []
        while True:
            if self._descriptor is None:
                if not self._hunt_descriptor(out):
                    return out
            elif self._descriptor.dtype == TYPE_MEASUREMENT and self.streaming:
                self._decode_nodes(out)
                return out
            else:
                n = self._descriptor.length
                if len(self._buf) < n:
                    return out
                out.append((self._descriptor, bytes(self._buf[:n])))
                del self._buf[:n]
                if self._descriptor.mode == MODE_SINGLE:
                    self._descriptor = None

    def _hunt_descriptor(self, out: list) -> bool:
        buf = self._buf
        at = buf.find(bytes((SYNC, ANSWER_SYNC)))
        if at < 0:  # keep a trailing A5: it may begin a descriptor split across reads
            at = len(buf) - (1 if buf.endswith(bytes((SYNC,))) else 0)
        self.bad_bytes += at
        del buf[:at]
        if len(buf) < DESCRIPTOR_LEN:
            return False
        self._descriptor = Descriptor.decode(bytes(buf[:DESCRIPTOR_LEN]))
        del buf[:DESCRIPTOR_LEN]
        out.append(self._descriptor)
        return True

    def _decode_nodes(self, out: list) -> None:
        buf = self._buf
        i = 0
        while True:
            confirm = CONFIRM if self._previous_q6 is not None else CONFIRM + 1
            if len(buf) - i < NODE_LEN * (1 + confirm):
                break  # wait for the windows that confirm this one
            previous, ok = self._previous_q6, True
            lost = -(-self._skipped // NODE_LEN)  # nodes' worth of bytes skipped since it
            for k in range(1 + confirm):
                window = buf[i + k * NODE_LEN : i + (k + 1) * NODE_LEN]
                if not plausible(window, previous, lost if k == 0 else 0):
                    ok = False
                    break
                previous = node_angle_q6(window)
            if ok:
                node = decode_node(buf[i : i + NODE_LEN])
                out.append(node)
                self.nodes += 1
                self._previous_q6 = node.angle_q6
                self._skipped = 0
                i += NODE_LEN
            else:
                self.bad_bytes += 1
                self._skipped += 1
                if self._skipped > STALE_AFTER_BYTES:
                    self._previous_q6 = None
                i += 1
        del buf[:i]

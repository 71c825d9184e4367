"""The line protocol between the guide computer and the gimbal/leash microcontroller
(`firmware/gimbal_leash/gimbal_leash.ino` is the other end), 115200 baud 8N1.

Every message is one ASCII sentence, NMEA-style: `$` KIND `,` FIELD ... `*` CS `\\r\\n`, where CS
is the XOR of every character between `$` and `*` (exclusive) as two upper-case hex digits.
Numbers are decimal integers: angles in milliradians, times in the board's milliseconds.

Host -> board:
    `$Q*CS`                      who are you? (the board answers with `$I`)
    `$G,<pan_mrad>,<tilt_mrad>*CS` gimbal set-point; pan about body z counter-clockwise, tilt
                                 positive looking down (as `gimbal_command_lcmt`)
Board -> host:
    `$I,gimbal_leash,<version>*CS`  hello: after boot and in answer to `$Q`
    `$A,<ms>,<pan_mrad>,<tilt_mrad>*CS`  measured gimbal angles (servo feedback), 50 Hz
    `$L,<ms>,<counts>*CS`        raw load-cell reading (HX711, 24-bit signed), each sample (80 Hz)
    `$E,<code>,<text>*CS`        a fault: 1 = load cell not responding, 2 = servo feedback lost

Example: `$G,3142,150*77` points the camera backwards, 0.15 rad down. The host turns counts
into newtons with the calibration of `drivers.config.TensionCalibration`.
"""

from __future__ import annotations

DEVICE_NAME = "gimbal_leash"
PROTOCOL_VERSION = 1
MAX_LINE = 96  # longer lines are noise [bytes]

ERROR_LOAD_CELL = 1
ERROR_SERVO = 2


class SentenceError(ValueError):
    """A line that is not a well-formed sentence with a correct checksum."""


def checksum(body: bytes) -> int:
    cs = 0
    for b in body:
        cs ^= b
    return cs


def encode(kind: str, *fields: object) -> bytes:
    body = ",".join([kind, *(str(f) for f in fields)]).encode("ascii")
    return b"$" + body + b"*%02X\r\n" % checksum(body)


def decode(line: bytes) -> tuple[str, list[str]]:
    """(kind, fields) of one line (without or with its line end)."""
    line = line.strip()
    if not line.startswith(b"$") or len(line) < 5 or line[-3:-2] != b"*":
        raise SentenceError(f"not a sentence: {line[:40]!r}")
    body, cs = line[1:-3], line[-2:]
    try:
        expected = int(cs, 16)
    except ValueError:
        raise SentenceError(f"bad checksum field {cs!r}") from None
    if checksum(body) != expected:
        raise SentenceError(f"checksum {cs.decode('ascii', 'replace')} does not match")
    try:
        kind, *fields = body.decode("ascii").split(",")
    except UnicodeDecodeError:
        raise SentenceError("not ASCII") from None
    return kind, fields


class LineStream:
    """Splits a byte stream into sentences. Bytes outside a sentence (before its `$`) and
    lines that fail to decode are counted, never fatal; partial lines wait for the rest."""

    def __init__(self) -> None:
        self.bad_bytes = 0
        self.bad_lines = 0
        self.sentences = 0
        self.last_problem = ""
        self._buf = bytearray()

    def reset(self) -> None:
        self._buf = bytearray()

    def feed(self, data: bytes) -> list[tuple[str, list[str]]]:
        self._buf += data
        out = []
        while True:
            start = self._buf.find(b"$")
            if start < 0:
                self._count_noise(len(self._buf))
                self._buf.clear()
                return out
            self._count_noise(start)
            del self._buf[:start]
            end = self._buf.find(b"\n")
            nxt = self._buf.find(b"$", 1)
            if 0 <= nxt < (end if end >= 0 else len(self._buf)):
                self._reject(bytes(self._buf[:nxt]), "sentence cut short")
                del self._buf[:nxt]
                continue
            if end < 0:
                if len(self._buf) > MAX_LINE:
                    self._reject(bytes(self._buf), "line too long")
                    self._buf.clear()
                return out
            line = bytes(self._buf[: end + 1])
            del self._buf[: end + 1]
            try:
                out.append(decode(line))
                self.sentences += 1
            except SentenceError as exc:
                self._reject(line, str(exc))

    def _count_noise(self, n: int) -> None:
        # Line ends between sentences are part of the protocol, not noise.
        self.bad_bytes += n - self._buf[:n].count(b"\r") - self._buf[:n].count(b"\n")

    def _reject(self, line: bytes, why: str) -> None:
        self.bad_lines += 1
        self.last_problem = f"{why}: {line[:40]!r}"

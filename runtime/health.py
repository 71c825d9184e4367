"""Per-channel health derived from the service table (openpilot's `SubMaster` checks).

A receiver knows, for each channel it listens to: *alive* (heard within a few expected
periods), *freq_ok* (measured rate within 0.8-1.2x the table's rate) and *valid* (the
publisher's own `valid` flag; a message type without one counts as valid when it decoded and
was finite). Control moves the robot only when the channels it needs are healthy.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

from runtime.services import Service

ALIVE_PERIODS = 5.0  # a channel is alive if heard within this many expected periods
MIN_ALIVE_WINDOW_S = 0.1  # never demand fresher than this [s]
RATE_WINDOW_S = 1.0  # the rate is measured over about this window [s]
FREQ_TOLERANCE = (0.8, 1.2)


@dataclass
class ChannelHealth:
    service: Service
    last_receive_utime: int | None = None
    valid: bool = False
    received: int = 0

    def __post_init__(self) -> None:
        n = max(5, int(self.service.rate_hz * RATE_WINDOW_S) + 1)
        self._times: deque[int] = deque(maxlen=n)

    def on_message(self, now_utime: int, valid: bool) -> None:
        self.last_receive_utime = now_utime
        self.valid = valid
        self.received += 1
        self._times.append(now_utime)

    def age_s(self, now_utime: int) -> float:
        if self.last_receive_utime is None:
            return float("inf")
        return (now_utime - self.last_receive_utime) * 1e-6

    @property
    def alive_window_s(self) -> float:
        """A channel heard within this long is alive (inf for a channel with no rate) [s]."""
        if self.service.rate_hz <= 0.0:
            return float("inf")
        return max(ALIVE_PERIODS / self.service.rate_hz, MIN_ALIVE_WINDOW_S)

    def alive(self, now_utime: int) -> bool:
        if self.service.rate_hz <= 0.0:
            return self.last_receive_utime is not None
        return self.age_s(now_utime) <= self.alive_window_s

    def measured_rate_hz(self) -> float:
        if len(self._times) < 2:
            return 0.0
        span = (self._times[-1] - self._times[0]) * 1e-6
        return (len(self._times) - 1) / span if span > 0 else 0.0

    def freq_ok(self) -> bool:
        if self.service.rate_hz <= 0.0:
            return True
        lo, hi = FREQ_TOLERANCE
        return lo * self.service.rate_hz <= self.measured_rate_hz() <= hi * self.service.rate_hz

    def summary(self, now_utime: int) -> dict:
        return {
            "alive": self.alive(now_utime),
            "valid": self.valid,
            "rate_hz": round(self.measured_rate_hz(), 2),
            "freq_ok": self.freq_ok(),
            "age_s": round(min(self.age_s(now_utime), 1e9), 3),
        }

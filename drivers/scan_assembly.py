"""Turns the RPLIDAR's stream of measurements into full revolutions on the even angle grid of
`lidar_scan_lcmt` (the sim's: `num_beams` beams from -pi, counter-clockwise, 0 = no return).

The device measures clockwise seen from above with 0 deg straight ahead, so a measurement at
`a` deg lies at -a in the message's counter-clockwise lidar frame. Each measurement goes to the
nearest beam of the grid; when several land on one beam the one nearest its centre wins, and a
beam that got no valid return stays 0. A revolution begins at a node with the start flag; if a
start flag was lost to line noise, an angle that falls back by more than half a turn closes the
revolution instead (counted).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drivers.rplidar_protocol import Measurement


@dataclass(frozen=True)
class Revolution:
    ranges: np.ndarray  # [m] on the grid, 0 = no return
    samples: int  # measurements the device sent in this revolution
    valid: int  # beams with a return


class RevolutionAssembler:
    def __init__(self, num_beams: int, range_min: float, range_max: float) -> None:
        self.num_beams = num_beams
        self.angle_min = -math.pi
        self.increment = 2 * math.pi / num_beams
        self.range_min, self.range_max = range_min, range_max
        self.missed_start_flags = 0
        self._angles: list[float] = []  # [rad, ccw]
        self._ranges: list[float] = []
        self._started = False  # a start flag has been seen (earlier nodes are a partial turn)
        self._last_deg: float | None = None
        self._swept = 0.0  # net clockwise rotation since the revolution's first node [deg]

    def reset(self) -> None:
        """Drop the revolution in progress (the port was closed or the scan restarted)."""
        self._angles, self._ranges = [], []
        self._started = False
        self._last_deg = None
        self._swept = 0.0

    def add(self, m: Measurement) -> Revolution | None:
        """Add one measurement; returns the revolution it completes, if any."""
        deg = m.angle_deg
        if self._last_deg is not None:  # signed: a step back (jitter, noise) undoes a step on
            self._swept += (deg - self._last_deg + 180.0) % 360.0 - 180.0
        self._last_deg = deg
        full_turn = self._started and self._swept >= 360.0
        done = None
        if m.start or full_turn:
            if not m.start:
                self.missed_start_flags += 1
            if self._started:
                done = self._resample()
            self._angles, self._ranges = [], []
            self._started = True
            self._swept = 0.0
        if self._started:
            self._angles.append(-math.radians(deg))
            self._ranges.append(m.distance_m)
        return done

    def _resample(self) -> Revolution:
        n = self.num_beams
        angles = np.asarray(self._angles)
        ranges = np.asarray(self._ranges)
        pos = (angles - self.angle_min) / self.increment
        beam = np.rint(pos).astype(int)
        off = np.abs(pos - beam)
        beam %= n
        ok = (ranges >= self.range_min) & (ranges <= self.range_max) & (ranges > 0)
        out = np.zeros(n)
        best = np.full(n, np.inf)
        for b, o, r in zip(beam[ok], off[ok], ranges[ok], strict=True):
            if o < best[b]:
                best[b], out[b] = o, r
        return Revolution(out, len(ranges), int(np.count_nonzero(out)))

"""The guided person's walk offset, estimated online from the hybrid states (architecture §3).

The paper's model has a pulled person walk along the leash. Real people do not: one keeps a
little beside the guide's track, another leans away from a wall. A constant angle delta between
the leash and the person's walking direction (`ModelParams.walk_offset`) is what such a bias
looks like to the model, and the local MPC predicts with the current estimate of it, as an
offset-free MPC carries a disturbance estimate: a person pulled straight settles l0 sin(delta)
beside the robot's track, which through a door decides between passing and touching a jamb.

Only steady taut walking is evidence: over each `window_s` the person must have walked at least
`min_walk_m` and the leash must have turned less than `max_turn_rate` (a person lagging in a
turn walks off the leash too, but that is the turn, not the person). Each such window's angle
between the person's displacement and the leash enters an average with time constant `tau_s`
of walking time; the estimate is bounded by `max_offset`.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from domain.config import require_positive
from domain.model import TAUT, Q, leash_unit, person_position
from domain.se2 import wrap_angle


@dataclass(frozen=True)
class WalkOffsetConfig:
    enabled: bool = True
    window_s: float = 0.5  # the person's displacement is taken over this long [s]
    min_walk_m: float = 0.12  # a window counts if the person walked this far (0.24 m/s) [m]
    max_turn_rate: float = 0.2  # ... and the leash turned slower than this [rad/s]
    tau_s: float = 3.0  # time constant of the average, in walking time [s]
    max_offset: float = 0.5  # bound on the estimate [rad]

    def __post_init__(self) -> None:
        require_positive(self, "window_s", "min_walk_m", "max_turn_rate", "tau_s", "max_offset")
        if self.max_offset >= 1.0:
            raise ValueError(f"max_offset must be below 1 rad, got {self.max_offset}")


class WalkOffsetEstimator:
    """Feed it every valid hybrid state; `offset` is the current estimate [rad]."""

    def __init__(self, cfg: WalkOffsetConfig) -> None:
        self.cfg = cfg
        self.offset = 0.0
        self.evidence_s = 0.0  # walking time that entered the estimate [s]
        # (t, person x, y, leash angle psi) of the current run of taut states
        self._taut: deque[tuple[float, float, float, float]] = deque()

    def update(self, t: float, q: Q, mode: int) -> None:
        if not self.cfg.enabled:
            return
        if mode != TAUT:
            self._taut.clear()
            return
        ex, ey = leash_unit(q.theta, q.phi)
        xh, yh = person_position(q)
        now = (t, float(xh), float(yh), math.atan2(ey, ex))
        if self._taut and t <= self._taut[-1][0]:
            return  # a repeated or older state says nothing new
        self._taut.append(now)
        while len(self._taut) > 2 and self._taut[1][0] <= t - self.cfg.window_s:
            self._taut.popleft()
        t0, x0, y0, psi0 = self._taut[0]
        span = t - t0
        if span < self.cfg.window_s:
            return
        dx, dy = now[1] - x0, now[2] - y0
        turn = wrap_angle(now[3] - psi0)
        if math.hypot(dx, dy) < self.cfg.min_walk_m or abs(turn) > self.cfg.max_turn_rate * span:
            return
        psi = psi0 + 0.5 * turn  # the leash's direction over the window
        angle = wrap_angle(math.atan2(dy, dx) - psi)
        if abs(angle) > 0.5 * math.pi:
            return  # walking against the leash: not pulled
        # Each state adds its own share of time: the windows overlap, the weights do not.
        step = t - self._taut[-2][0]
        gain = 1.0 - math.exp(-step / self.cfg.tau_s)
        bound = self.cfg.max_offset
        self.offset = min(bound, max(-bound, self.offset + gain * (angle - self.offset)))
        self.evidence_s += step

"""The leash and its load cell (architecture §5): a rest length l0 (centre to centre), a stiff
spring with damping beyond it (the leash in series with the person's arm, which gives much more
than the leash does), and a load cell at the robot that reads the hanging leash's own pull
(below F_bar = 12 N) when slack."""

from __future__ import annotations

import math

from sim.config import LeashConfig


class Leash:
    def __init__(self, cfg: LeashConfig, length: float, arm_stiffness: float = math.inf) -> None:
        self.cfg = cfg
        self.length = length  # l0 [m]
        self.stiffness = 1.0 / (1.0 / cfg.stiffness + 1.0 / arm_stiffness)  # in series [N/m]

    def spring_force(self, distance: float, distance_rate: float) -> float:
        """Tension carried by the extended leash [N]; 0 when slack (distance <= l0)."""
        stretch = distance - self.length
        if stretch <= 0.0:
            return 0.0
        return max(0.0, self.stiffness * stretch + self.cfg.damping * distance_rate)

    def true_tension(self, spring: float) -> float:
        """What an ideal load cell reads: the spring force, or the hanging leash's pull."""
        return max(spring, self.cfg.slack_tension)

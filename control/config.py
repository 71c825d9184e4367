"""Configuration of the control process (scenario section `control`; architecture §2).

Ages are compared against the `utime` the data refers to, on the runtime's clock. The paper
gives no figures for the command loop; the defaults are chosen for guiding a person at
0.3-1.0 m/s: a plan is refreshed at 10 Hz and the hybrid state at 50 Hz, so the age limits
are about five of their periods plus the planner's solve time.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ControlConfig:
    rate_hz: float = 100.0  # command rate to the robot [Hz]
    max_accel: float = 1.0  # planar acceleration limit, |d(vx, vy)/dt| [m/s^2]
    max_yaw_accel: float = 2.0  # yaw acceleration limit [rad/s^2]
    max_plan_age_s: float = 0.5  # a plan whose start state is older is stale -> stop [s]
    max_state_age_s: float = 0.25  # a hybrid state older than this is stale -> stop [s]
    max_future_s: float = 0.05  # clock skew tolerated for data stamped ahead of now [s]
    max_horizon_s: float = 10.0  # a plan reaching further than this is rejected [s]
    limit_margin: float = 0.02  # relative slack on the model's input limits before rejecting [-]
    tension_comfort: float = 60.0  # above this filtered leash tension the robot slows [N]
    tension_min_scale: float = 0.3  # the slow-down never scales the command below this [-]
    stats_window_s: float = 60.0  # tick-period statistics cover this much recent time [s]
    start_hold_s: float = 0.2  # a (re)started control sends zeros this long before following [s]

    def __post_init__(self) -> None:
        positive = (
            "rate_hz",
            "max_accel",
            "max_yaw_accel",
            "max_plan_age_s",
            "max_state_age_s",
            "max_horizon_s",
            "tension_comfort",
            "stats_window_s",
        )
        for name in positive:
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        if self.max_future_s < 0.0 or self.limit_margin < 0.0 or self.start_hold_s < 0.0:
            raise ValueError("max_future_s, limit_margin and start_hold_s must not be negative")
        if not 0.0 < self.tension_min_scale <= 1.0:
            raise ValueError(f"tension_min_scale must be in (0, 1], got {self.tension_min_scale}")

    @property
    def period_s(self) -> float:
        return 1.0 / self.rate_hz

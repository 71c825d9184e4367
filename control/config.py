"""Configuration of the control process (scenario section `control`; architecture §2).

Ages are compared against the `utime` the data refers to, on the runtime's clock. The paper
gives no figures for the command loop; the defaults are chosen for guiding a person at
0.3-1.0 m/s. The age limits sit just past the data's normal worst age, so that a silent
producer stops the robot early while a healthy one never does (issue 12):

* a hybrid state (50 Hz) is stale after five of its periods, 0.1 s: the alive rule of
  runtime.health. Measured in five `make run-robot` missions (`paper_doorway`, load 2-6): at
  most 0.037 s old at a control tick (p99 0.026 s);
* a plan is stamped with the hybrid state it started from and replaced at 10 Hz, so it is
  normally up to one state period + one planning period + the MPC's 80 ms deadline old
  (0.2 s); it is stale after one more planning period (one plan lost or late), 0.3 s.
  Measured: at most 0.23 s while walking; only the first plans of a mission, behind the
  first global search, arrive older (0.3-0.5 s), when the robot is still standing.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ControlConfig:
    rate_hz: float = 100.0  # command rate to the robot [Hz]
    max_accel: float = 1.0  # planar acceleration limit, |d(vx, vy)/dt| [m/s^2]
    max_yaw_accel: float = 2.0  # yaw acceleration limit [rad/s^2]
    max_plan_age_s: float = 0.3  # a plan whose start state is older is stale -> zero [s]
    max_state_age_s: float = 0.1  # a hybrid state older than this is stale -> zero [s]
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

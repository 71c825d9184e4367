"""The plan's input for *now*, and the acceleration limits on the command (architecture §2).

Interpolation is a zero-order hold: input k applies on [t[k], t[k+1]), exactly as the
`local_plan_lcmt` contract says, i.e. the inputs the planner's predicted (collision-checked)
trajectory was integrated with. Linear interpolation between knots would send inputs the
planner never predicted with, so the robot would drift off that trajectory; the steps between
knots are smoothed by the acceleration limits here and by the robot's own command filters.
After the last knot the horizon has passed and there is no input (the caller sends zero, the
paper's rule).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from domain.knots import knot_at
from domain.model import U
from lcmtypes.local_plan_lcmt import local_plan_lcmt

ZERO = U(0.0, 0.0, 0.0)


@dataclass(frozen=True)
class PlanSample:
    u: U  # the planned input now [m/s, m/s, rad/s]
    mode: int  # the planned leash mode now (0 slack, 1 taut)
    knot: int  # index of the knot interval in force


@dataclass(frozen=True)
class Plan:
    """An accepted local plan, with the arrays the follower needs."""

    plan_id: int
    utime: int  # time of the state the plan starts from [us]
    status: int  # 0 ok, 1 safe stop, 2 goal reached, 3 no path
    reason: str
    arrival_utime: int  # when control received it [us]
    t: np.ndarray  # knot times from utime [s]
    vx: np.ndarray  # [m/s]
    vy: np.ndarray  # [m/s]
    omega: np.ndarray  # [rad/s]
    mode: np.ndarray

    @classmethod
    def from_msg(cls, msg: local_plan_lcmt, arrival_utime: int) -> Plan:
        return cls(
            msg.plan_id,
            msg.utime,
            msg.status,
            msg.reason,
            arrival_utime,
            np.asarray(msg.t, dtype=float),
            np.asarray(msg.vx, dtype=float),
            np.asarray(msg.vy, dtype=float),
            np.asarray(msg.omega, dtype=float),
            np.asarray(msg.mode, dtype=int),
        )

    @property
    def end_utime(self) -> int:
        """The end of the horizon: the last knot's time [us]."""
        return self.utime + (round(self.t[-1] * 1e6) if self.t.size else 0)

    def sample(self, now_utime: int) -> PlanSample | None:
        """The input holding at `now_utime`, or None once the horizon has passed.

        Before the first knot (a plan stamped slightly ahead of this clock) input 0 holds."""
        if self.t.size < 2 or now_utime >= self.end_utime:
            return None
        s = (now_utime - self.utime) * 1e-6
        k = knot_at(self.t, s)
        k = min(max(k, 0), self.t.size - 2)  # the last knot only closes the last interval
        u = U(float(self.vx[k]), float(self.vy[k]), float(self.omega[k]))
        return PlanSample(u, int(self.mode[k]), k)


class AccelLimiter:
    """Moves the command toward a target no faster than the acceleration limits.

    The planar limit bounds the change of the velocity vector (vx, vy) by its norm, so the
    direction of a change is kept; the yaw rate has its own limit."""

    def __init__(self, max_accel: float, max_yaw_accel: float) -> None:
        self.max_accel = max_accel  # [m/s^2]
        self.max_yaw_accel = max_yaw_accel  # [rad/s^2]
        self.command = ZERO

    def step(self, target: U, dt: float) -> U:
        """The command after `dt` seconds of moving toward `target`."""
        c = self.command
        dvx, dvy = target.vx - c.vx, target.vy - c.vy
        dv = math.hypot(dvx, dvy)
        max_dv = self.max_accel * dt
        if dv > max_dv:
            dvx, dvy = dvx * max_dv / dv, dvy * max_dv / dv
        max_dw = self.max_yaw_accel * dt
        dw = min(max(target.omega - c.omega, -max_dw), max_dw)
        self.command = U(c.vx + dvx, c.vy + dvy, c.omega + dw)
        return self.command

    def reset(self) -> U:
        """An immediate zero (e-stop, expired horizon): the limits do not apply."""
        self.command = ZERO
        return self.command

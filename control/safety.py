"""The safety layer between the plan and the robot (issue 6, architecture §2).

Every tick, `assess` decides whether the plan may be followed, and if not why (an `Override`
code and a human-readable reason, both published on `velocity_command` and in the status).
Each override has one action:

* ZERO: an immediate zero command, which the robot's own command filters turn into a stop
  within about 90 ms: e-stop latched, no plan ever received, the plan's horizon has passed (the
  paper's rule: the robot stops at the end of a trajectory), and any doubt about the inputs
  (a stale plan or state, an invalid state, a dead robot state estimate, a rejected plan with
  no accepted one to follow). A guide whose data are stale must not keep walking for the
  half-second a ramp at the acceleration limit would take;
* STOP: a controlled stop, decelerating at the acceleration limits to zero, when the plan
  itself says stop (safe stop, goal reached, no path): the planner chose it, nothing is wrong
  with the inputs. The last command is never repeated;
* SLOW: the plan is followed, scaled down, while the leash tension exceeds a comfort limit.

`check_plan` rejects plans that are non-finite, inconsistent or out of bounds before they are
ever followed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum, IntEnum

import numpy as np

from control.config import ControlConfig
from control.plan_follower import Plan
from domain.model import ModelParams, U
from lcmtypes.hybrid_state_lcmt import hybrid_state_lcmt
from lcmtypes.local_plan_lcmt import local_plan_lcmt


class Action(Enum):
    FOLLOW = "follow"
    SLOW = "slow"
    STOP = "stop"  # decelerate at the limits to zero
    ZERO = "zero"  # zero now


class Override(IntEnum):
    """`velocity_command_lcmt.override_code` values, in the order `assess` checks them."""

    NONE = 0
    ESTOP = 1
    NO_PLAN = 2
    HORIZON_PASSED = 3
    PLAN_REJECTED = 4
    PLAN_SAFE_STOP = 5
    GOAL_REACHED = 6
    NO_PATH = 7
    ROBOT_STATE_LOST = 8
    STATE_STALE = 9
    STATE_INVALID = 10
    PLAN_STALE = 11
    TENSION_HIGH = 12
    SHUTDOWN = 13  # the last command of a stopping control process
    STARTING = 14  # control's first moments: it listens for a held e-stop before moving

    @property
    def action(self) -> Action:
        return _ACTIONS.get(self, Action.ZERO)


_ACTIONS = {
    Override.NONE: Action.FOLLOW,
    Override.TENSION_HIGH: Action.SLOW,
    Override.PLAN_SAFE_STOP: Action.STOP,
    Override.GOAL_REACHED: Action.STOP,
    Override.NO_PATH: Action.STOP,
}

#: Plan statuses that mean "stop" (local_plan_lcmt.status).
_STOP_STATUS = {
    local_plan_lcmt.SAFE_STOP: Override.PLAN_SAFE_STOP,
    local_plan_lcmt.GOAL_REACHED: Override.GOAL_REACHED,
    local_plan_lcmt.NO_PATH: Override.NO_PATH,
    local_plan_lcmt.UNREACHABLE: Override.NO_PATH,
}


@dataclass(frozen=True)
class Verdict:
    override: Override
    reason: str
    scale: float = 1.0  # applied to the command under Action.SLOW [-]

    @property
    def action(self) -> Action:
        return self.override.action


@dataclass(frozen=True)
class Rejection:
    plan_id: int
    kind: str  # short category, the key of the rejection counters
    detail: str

    def __str__(self) -> str:
        return f"plan {self.plan_id} rejected: {self.detail}"


def check_plan(
    msg: local_plan_lcmt,
    now_utime: int,
    current: Plan | None,
    params: ModelParams,
    cfg: ControlConfig,
) -> Rejection | None:
    """Why `msg` must not be followed, or None if it may be."""
    reason = _plan_problem(msg, now_utime, current, params, cfg)
    return None if reason is None else Rejection(msg.plan_id, *reason)


def _plan_problem(
    msg: local_plan_lcmt,
    now_utime: int,
    current: Plan | None,
    params: ModelParams,
    cfg: ControlConfig,
) -> tuple[str, str] | None:
    n = msg.num_knots
    arrays = (msg.t, msg.x, msg.y, msg.theta, msg.phi, msg.l, msg.force, msg.vx, msg.vy, msg.omega)
    if any(len(a) != n for a in (*arrays, msg.mode)):
        return ("shape", f"arrays do not have num_knots = {n} entries")
    values = np.asarray(arrays, dtype=float)
    scalars = (msg.cost, msg.solve_time_ms)
    if not np.isfinite(values).all() or not all(math.isfinite(v) for v in scalars):
        return ("non_finite", "non-finite value in the plan")
    if msg.status not in (0, *_STOP_STATUS):
        return ("status", f"unknown status {msg.status}")
    if not msg.valid:
        return ("invalid", f"plan marked invalid ({msg.reason or 'no reason'})")
    if msg.status == 0 and n < 2:
        return ("shape", f"a plan to follow needs 2 knots or more, got {n}")
    if current is not None and msg.utime < current.utime:
        return ("order", f"starts before the current plan {current.plan_id}")
    if msg.utime > now_utime + cfg.max_future_s * 1e6:
        return ("time", "plan stamped in the future (clock skew?)")
    t, (vx, vy, w) = values[0], values[-3:]
    if n and (t[0] < 0.0 or (n > 1 and np.any(np.diff(t) <= 0.0))):
        return ("time", "knot times must start at >= 0 and increase")
    if n and t[-1] > cfg.max_horizon_s:
        return ("time", f"horizon {t[-1]:.1f} s exceeds {cfg.max_horizon_s:.1f} s")
    if np.any((np.asarray(msg.mode) != 0) & (np.asarray(msg.mode) != 1)):
        return ("bounds", "mode must be 0 (slack) or 1 (taut)")
    k = 1.0 + cfg.limit_margin
    if np.any(np.hypot(vx, vy) > params.max_speed * k):
        return ("bounds", f"|v| {np.hypot(vx, vy).max():.2f} m/s over the limit")
    if np.any(np.abs(vy) > params.max_lateral_speed * k):
        return ("bounds", f"|vy| {np.abs(vy).max():.2f} m/s over the limit")
    if np.any(np.abs(w) > params.max_yaw_rate * k):
        return ("bounds", f"|omega| {np.abs(w).max():.2f} rad/s over the limit")
    return None


def clamp_to_limits(u: U, params: ModelParams) -> U:
    """The command inside the model's input limits (what an accepted plan is allowed to ask)."""
    vy = min(max(u.vy, -params.max_lateral_speed), params.max_lateral_speed)
    speed = math.hypot(u.vx, vy)
    k = params.max_speed / speed if speed > params.max_speed else 1.0
    w = min(max(u.omega, -params.max_yaw_rate), params.max_yaw_rate)
    return U(u.vx * k, vy * k, w)


def tension_scale(tension: float, params: ModelParams, cfg: ControlConfig) -> float:
    """The command scale that brings the tension back to the comfort limit.

    The paper's tension model F = beta1 (v . e_l) + beta2 is affine in the robot's speed, so
    scaling the speed by (F_c - beta2) / (F - beta2) would bring F to F_c; 1 below F_c."""
    if tension <= cfg.tension_comfort:
        return 1.0
    scale = (cfg.tension_comfort - params.beta2) / max(tension - params.beta2, 1e-6)
    return min(max(scale, cfg.tension_min_scale), 1.0)


def _age_s(now_utime: int, utime: int) -> float:
    return (now_utime - utime) * 1e-6


def assess(
    now_utime: int,
    *,
    plan: Plan | None,
    rejection: Rejection | None,
    state: hybrid_state_lcmt | None,
    robot_alive: bool,
    estop_latched: bool,
    params: ModelParams,
    cfg: ControlConfig,
) -> Verdict:
    """The first override that applies, in the order of `Override`, or `Override.NONE`.

    `rejection` is the reason the newest plan message was rejected, if no plan was accepted
    since. A rejected message (corrupted, out of bounds) does not cancel the accepted plan: that
    one is followed while it is fresh, so garbage on `local_plan` cannot make the robot crawl;
    once it ages out the stop names the rejection. `robot_alive` is the health of
    `state_estimator` (the robot's own state estimate)."""
    if estop_latched:
        return Verdict(Override.ESTOP, "e-stop latched")
    if plan is None:
        if rejection is None:
            return Verdict(Override.NO_PLAN, "no plan received yet")
        return Verdict(Override.PLAN_REJECTED, str(rejection))
    rejected = f"; newest {rejection}" if rejection is not None else ""
    if plan.status == 0 and now_utime >= plan.end_utime:
        return Verdict(Override.HORIZON_PASSED, f"plan {plan.plan_id}: horizon passed{rejected}")
    if plan.status in _STOP_STATUS:
        why = f": {plan.reason}" if plan.reason else ""
        return Verdict(_STOP_STATUS[plan.status], f"plan {plan.plan_id} status {plan.status}{why}")
    if not robot_alive:
        return Verdict(Override.ROBOT_STATE_LOST, "state_estimator not alive")
    if state is None:
        return Verdict(Override.STATE_STALE, "no hybrid state received")
    state_age = _age_s(now_utime, state.utime)
    if state_age > cfg.max_state_age_s or state_age < -cfg.max_future_s:
        return Verdict(Override.STATE_STALE, f"hybrid state age {state_age:.3f} s")
    if not state.valid:
        return Verdict(Override.STATE_INVALID, "hybrid state not valid")
    plan_age = _age_s(now_utime, plan.utime)
    if plan_age > cfg.max_plan_age_s:
        override = Override.PLAN_STALE if rejection is None else Override.PLAN_REJECTED
        return Verdict(override, f"plan {plan.plan_id} age {plan_age:.3f} s{rejected}")
    scale = tension_scale(state.tension, params, cfg)
    if scale < 1.0:
        return Verdict(Override.TENSION_HIGH, f"tension {state.tension:.0f} N, x{scale:.2f}", scale)
    return Verdict(Override.NONE, "")


class EStopLatch:
    """An e-stop that latches on `engage` and clears only on an explicit `release`.

    A message that says both engage and release engages: the safe reading wins."""

    def __init__(self) -> None:
        self.latched = False
        self.source = ""
        self.engagements = 0

    def on_message(self, engage: bool, release: bool, source: str) -> None:
        if engage:
            self.latched = True
            self.source = source
            self.engagements += 1
        elif release:
            self.latched = False
            self.source = source

"""Zero-order-hold interpolation of the plan and the acceleration limits (control.plan_follower)."""

from __future__ import annotations

import math

import numpy as np

from control.config import ControlConfig
from control.plan_follower import AccelLimiter, Plan
from domain.model import SLACK, TAUT, U
from tests.control.peers import Rig, make_plan

T = [0.0, 0.5, 1.0, 1.5, 2.0]
VX = [0.2, 0.5, 0.3, 0.6, 0.6]  # the last knot repeats the previous input
W = [0.0, 0.4, -0.4, 0.1, 0.1]
START = 3_000_000  # [us]


def _plan() -> Plan:
    return Plan.from_msg(make_plan(START, T, VX, omega=W, mode=[1, 1, 0, 0, 0]), START)


def test_input_at_each_knot_is_that_knots_input():
    plan = _plan()
    for k in range(len(T) - 1):
        s = plan.sample(START + round(T[k] * 1e6))
        assert s is not None and s.knot == k
        assert s.u.vx == VX[k] and math.isclose(s.u.omega, W[k], rel_tol=1e-6)


def test_a_sample_on_a_knot_of_a_tenth_of_a_second_takes_that_knot():
    # Knot times as float32 message fields, elapsed times from microsecond stamps: compared
    # as they are, 0.3 s after the stamp fell before the float32 knot 0.3 (0.30000001).
    t = [round(0.1 * k, 1) for k in range(26)]
    plan = Plan.from_msg(make_plan(START, t, [0.01 * k for k in range(26)]), START)
    for k in range(25):
        s = plan.sample(START + 100_000 * k)
        assert s is not None and s.knot == k


def test_input_between_knots_holds_the_earlier_knot():
    plan = _plan()
    for k in range(len(T) - 1):
        for frac in (0.01, 0.5, 0.99):
            s = plan.sample(START + round((T[k] + frac * (T[k + 1] - T[k])) * 1e6))
            assert s is not None and s.knot == k and s.u.vx == VX[k]
            assert s.mode == [TAUT, TAUT, SLACK, SLACK][k]


def test_no_input_once_the_horizon_has_passed():
    plan = _plan()
    assert plan.sample(START + 1_999_999) is not None
    assert plan.sample(START + 2_000_000) is None  # the horizon is half-open, like the intervals
    assert plan.sample(START + 9_000_000) is None


def test_node_sends_the_plans_input_at_every_tick():
    """Through the node and the runtime: `plan_vx` equals the hold value at each 100 Hz tick,
    and with generous acceleration limits the command equals it too. One plan is followed for
    0.39 s, longer than a plan stays fresh by default (0.3 s): its age limit is raised here."""
    rig = Rig(ControlConfig(max_accel=100.0, max_yaw_accel=100.0, max_plan_age_s=0.5))
    rig.run(0.295)  # past control's start hold (ControlConfig.start_hold_s)
    now = rig.rt.now_utime()
    t = [0.1 * k for k in range(5)]
    vx = [0.1, 0.4, 0.2, 0.7, 0.7]
    rig.inject("local_plan", make_plan(now, t, vx, plan_id=4))
    commands = rig.run(0.39)
    assert len(commands) == 39
    for c in commands:
        s = (c.utime - now) * 1e-6
        k = min(int(np.floor(s / 0.1 + 1e-9)), 3)
        assert c.plan_id == 4 and c.override_code == 0
        assert math.isclose(c.plan_vx, vx[k], abs_tol=1e-6)
        assert math.isclose(c.vx, vx[k], abs_tol=1e-6)


def test_acceleration_limits_bound_every_step_and_keep_direction():
    lim = AccelLimiter(max_accel=1.0, max_yaw_accel=2.0)
    target = U(0.6, 0.3, -1.0)
    prev = lim.command
    for _ in range(200):
        u = lim.step(target, 0.01)
        assert math.hypot(u.vx - prev.vx, u.vy - prev.vy) <= 0.01 + 1e-12
        assert abs(u.omega - prev.omega) <= 0.02 + 1e-12
        assert math.isclose(u.vx * target.vy, u.vy * target.vx, abs_tol=1e-12)  # same direction
        prev = u
    assert prev == target  # reached after |dv| / a = 0.67 s and |dw| / alpha = 0.5 s
    assert lim.reset() == U(0.0, 0.0, 0.0)

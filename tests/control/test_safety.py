"""The safety layer on the running node, in lockstep with injected messages (control.safety)."""

from __future__ import annotations

import math
import struct
from itertools import pairwise

from control.config import ControlConfig
from control.plan_follower import Plan
from control.safety import Override, assess
from domain.model import ModelParams
from lcmtypes.estop_lcmt import estop_lcmt
from lcmtypes.gamepad_lcmt import gamepad_lcmt
from lcmtypes.hybrid_state_lcmt import hybrid_state_lcmt
from perception.config import PerceptionConfig
from planning.config import PlanningConfig
from runtime.node import NodeState
from tests.control.peers import Rig, make_plan

CRUISE = (0.8, 0.0, 0.0)
STEP = 1.0 * 0.01 + 1e-6  # the default planar limit over one 100 Hz tick [m/s]
# Following ticks left once a peer goes silent (control.config): a hybrid state is stale after
# five of its 50 Hz periods (0.1 s), a plan 0.3 s after its stamp (two 10 Hz planning periods,
# the MPC's 80 ms deadline and a state period); the last one was heard up to a period before.
STATE_STALE_TICKS = 11
PLAN_STALE_TICKS = (29, 32)


def _cruising_rig(cfg: ControlConfig | None = None) -> Rig:
    rig = Rig(cfg)
    rig.peers.plan_u = CRUISE
    rig.run(2.0)
    assert math.isclose(rig.last.vx, 0.8, rel_tol=1e-6) and rig.last.override_code == 0
    return rig


def _is_zero(pad: gamepad_lcmt) -> bool:
    return list(pad.leftStickAnalog) == [0.0, 0.0] and list(pad.rightStickAnalog) == [0.0, 0.0]


def _assert_zero_at_once(commands, override: Override) -> None:
    """Doubt about the inputs: a zero from the first tick that sees it (the robot's filters then
    stop it within about 90 ms, tests/sim), never a ramp that keeps walking on stale data."""
    assert commands and all(c.override_code == override and not c.valid for c in commands)
    assert all(c.vx == 0.0 and c.vy == 0.0 and c.omega == 0.0 for c in commands)


def _assert_controlled_stop(commands, override: Override) -> None:
    """Decelerating by at most the limit each tick, never speeding up, reaching and holding 0."""
    assert all(c.override_code == override and not c.valid for c in commands)
    vx = [c.vx for c in commands]
    assert all(0.0 <= b <= a and a - b <= STEP for a, b in pairwise(vx))
    assert vx[0] > 0.7  # a ramp, not a jump to zero
    zero_at = vx.index(0.0)
    assert zero_at <= 0.8 / 0.01 + 1  # 0.8 m/s at 1 m/s^2: 0.8 s
    assert all(v == 0.0 for v in vx[zero_at:])


def test_zero_command_at_100_hz_when_no_plan_ever_arrived():
    rig = Rig()
    commands = rig.run(2.0)
    assert len(rig.gamepads) == len(commands) == 201  # t = 0, 0.01, ..., 2.0 s
    assert all(_is_zero(p) for p in rig.gamepads)
    starting = [c for c in commands if c.utime < 200_000]  # ControlConfig.start_hold_s
    assert len(starting) == 20 and {c.override_code for c in starting} == {Override.STARTING}
    assert {c.override_code for c in commands[20:]} == {Override.NO_PLAN}
    assert {c.plan_id for c in commands} == {-1} and rig.last.reason == "no plan received yet"
    assert rig.control.state() == NodeState.RUNNING  # waiting for a plan is not a fault


def test_an_expired_plan_gives_zero_within_one_tick():
    rig = Rig()
    rig.run(0.5)
    start = rig.rt.now_utime()
    rig.inject("local_plan", make_plan(start, [0.0, 0.1, 0.2, 0.305], [0.3] * 4, plan_id=7))
    commands = rig.run(0.5)
    moving = [c for c in commands if c.utime < start + 305_000]
    after = [c for c in commands if c.utime >= start + 305_000]
    assert moving[-1].vx > 0.2 and moving[-1].override_code == 0
    assert after[0].utime - start < 305_000 + 10_000  # the first tick past the horizon
    assert all(c.vx == 0.0 and c.override_code == Override.HORIZON_PASSED for c in after)
    assert after[0].plan_id == 7 and "horizon passed" in after[0].reason
    assert _is_zero(rig.gamepads[-1])


def test_a_stale_hybrid_state_gives_a_zero_at_once():
    rig = _cruising_rig()
    rig.peers.state_on = False  # perception goes silent; plans keep coming
    commands = rig.run(1.5)
    stopping = [c for c in commands if c.override_code != 0]
    assert len(commands) - len(stopping) <= STATE_STALE_TICKS
    _assert_zero_at_once(stopping, Override.STATE_STALE)
    assert _is_zero(rig.gamepads[-1]) and "hybrid state age" in rig.last.reason
    assert rig.control.state() == NodeState.DEGRADED
    rig.peers.state_on = True  # perception is back: the robot resumes, within the limit
    resumed = rig.run(1.0)
    assert resumed[-1].override_code == 0 and 0.0 < resumed[-1].vx <= 100 * STEP


def test_invalid_state_dead_robot_estimate_and_stale_plan_each_give_a_zero():
    for what, override in (
        ("state_valid", Override.STATE_INVALID),
        ("robot_alive", Override.ROBOT_STATE_LOST),
    ):
        rig = _cruising_rig()
        setattr(rig.peers, what, False)
        stopping = [c for c in rig.run(1.5) if c.override_code != 0]
        _assert_zero_at_once(stopping, override)
    rig = _cruising_rig()
    rig.peers.plan_u = None  # the planner goes silent: the last plan ages past 0.3 s
    commands = rig.run(1.6)
    stopping = [c for c in commands if c.override_code != 0]
    assert PLAN_STALE_TICKS[0] <= len(commands) - len(stopping) <= PLAN_STALE_TICKS[1]
    _assert_zero_at_once(stopping, Override.PLAN_STALE)


def test_after_a_stop_the_command_restarts_from_the_robots_measured_speed():
    """Not from the command held before the gap: after a stall the limiter starts again from
    what the robot reports (here 0.3 m/s), so there is no lurch back to the old 0.8 m/s."""
    rig = _cruising_rig()
    rig.peers.state_on = False
    rig.run(0.5)  # stopped on the stale state
    rig.peers.robot_vx = 0.3
    rig.peers.state_on = True
    resumed = [c for c in rig.run(0.2) if c.override_code == 0]
    assert resumed and abs(resumed[0].vx - 0.3) <= STEP
    assert all(b - a <= STEP for a, b in pairwise(c.vx for c in resumed))


def test_a_command_beyond_the_limits_is_clipped_where_it_is_sent_and_counted():
    rig = _cruising_rig()
    rig.peers.robot_vx = 1e6  # a resumed command would start from this report
    rig.peers.state_on = False
    rig.run(0.5)
    rig.peers.state_on = True
    resumed = [c for c in rig.run(0.2) if c.override_code == 0]
    assert max(abs(c.vx) for c in resumed) <= rig.control.params.max_speed
    assert max(abs(c.vx) for c in rig.commands) <= rig.control.params.max_speed


def test_plan_statuses_that_mean_stop():
    for status, override in ((1, Override.PLAN_SAFE_STOP), (2, Override.GOAL_REACHED)):
        rig = _cruising_rig()
        rig.peers.plan_u = None
        now = rig.rt.now_utime()
        rig.inject("local_plan", make_plan(now, [0.0, 1.0], [0.8, 0.8], plan_id=99, status=status))
        stopping = rig.run(1.0)
        _assert_controlled_stop(stopping, override)
        assert rig.last.plan_id == 99


def _nan_plan_bytes(utime: int) -> bytes:
    """A plan whose first vx is NaN, written into the encoded bytes (no publisher would)."""
    msg = make_plan(utime, [0.0, 1.0, 2.0], [0.5, 0.5, 0.5], plan_id=50)
    marker = struct.pack(">fff", 0.5, 0.5, 0.5)  # the vx array, big-endian like LCM
    data = msg.encode()
    i = data.index(marker)
    return data[:i] + struct.pack(">f", math.nan) + data[i + 4 :]


def test_nan_and_out_of_bounds_plans_are_rejected_and_counted():
    rig = _cruising_rig()
    rig.peers.plan_u = None
    now = rig.rt.now_utime()
    rig.rt.inject("local_plan", _nan_plan_bytes(now))
    following = rig.run(0.3)  # a corrupted message does not cancel the accepted plan ...
    assert all(c.override_code == 0 and math.isclose(c.vx, 0.8, rel_tol=1e-6) for c in following)
    assert following[-1].plan_id != 50  # ... and never becomes the current plan
    too_fast = make_plan(rig.rt.now_utime(), [0.0, 1.0, 2.0], [1.5, 1.5, 1.5], plan_id=51)
    backwards = make_plan(rig.rt.now_utime(), [0.0, 1.0, 0.5], [0.5, 0.5, 0.5], plan_id=52)
    rig.inject("local_plan", too_fast)
    rig.inject("local_plan", backwards)
    rig.run(1.0)
    detail = rig.published_detail()
    assert detail["plans"]["rejected_by_kind"] == {"non_finite": 1, "bounds": 1, "time": 1}
    assert "plan 52 rejected: knot times" in detail["plans"]["last_rejection"]
    assert rig.control.nonfinite_drops == 0  # counted as a rejected plan, not a dropped message
    assert rig.last.vx == 0.0 and rig.last.override_code == Override.PLAN_REJECTED
    rig.peers.plan_u = CRUISE  # a good plan clears the rejection
    rig.run(0.5)
    assert rig.last.override_code == 0 and rig.last.vx > 0.0


def test_the_estop_latches_and_releases_only_when_told():
    rig = _cruising_rig()
    engage, hold, release = estop_lcmt(), estop_lcmt(), estop_lcmt()
    engage.engage, engage.source = True, "operator"
    release.release, release.source = True, "operator"
    rig.inject("estop", engage)
    commands = rig.run(1.0)
    assert commands[0].vx == 0.0  # the very next tick, no ramp
    assert all(c.vx == 0.0 and c.override_code == Override.ESTOP for c in commands)
    rig.inject("estop", hold)  # neither engage nor release: stays latched
    assert all(c.override_code == Override.ESTOP for c in rig.run(1.0))
    assert rig.control.status_detail()["estop"] == {
        "latched": True,
        "source": "operator",
        "engagements": 1,
    }
    rig.inject("estop", release)
    resumed = rig.run(0.5)
    assert resumed[0].override_code == 0 and resumed[0].vx <= STEP  # ramps up from zero
    assert resumed[-1].vx > 0.4


def test_high_tension_scales_the_command_down():
    rig = _cruising_rig()
    rig.peers.tension = 90.0  # [N], over the 60 N comfort limit
    commands = rig.run(2.0)
    expected = 0.8 * (60.0 - 15.85) / (90.0 - 15.85)  # the paper's affine tension model
    assert commands[-1].override_code == Override.TENSION_HIGH
    assert math.isclose(commands[-1].vx, expected, rel_tol=1e-4)
    assert math.isclose(commands[-1].plan_vx, 0.8, rel_tol=1e-6) and commands[-1].valid
    vx = [c.vx for c in commands]
    assert all(a - b <= STEP for a, b in pairwise(vx))


def test_stopping_control_sends_a_last_zero():
    rig = _cruising_rig()
    rig.rt.stop()
    assert _is_zero(rig.gamepads[-1]) and rig.last.override_code == Override.SHUTDOWN
    assert rig.statuses[-1].state == NodeState.STOPPING


def test_status_reports_tick_period_and_plan_latency():
    rig = _cruising_rig()
    rig.run(1.0)
    detail = rig.published_detail()
    tick = detail["tick_period"]
    assert tick["p50_ms"] == tick["max_ms"] == 10.0 and tick["jitter_p99_ms"] == 0.0
    assert detail["plan_to_command"]["n"] >= 29 and detail["plan_to_command"]["max_ms"] == 0.0
    assert detail["override"] == "none" and detail["channels"]["hybrid_state"]["alive"]
    assert rig.statuses[-1].loop_rate == 100.0


def test_the_age_limits_sit_just_past_a_healthy_stacks_worst_age():
    """A plan as old as a healthy planner's get (a state period, a planning period and the MPC's
    deadline) and a state four periods old are followed; a plan one planning period older, or
    a state past five periods (runtime.health's alive rule), stops the robot."""
    cfg, params = ControlConfig(), ModelParams()
    planning, perception = PlanningConfig(), PerceptionConfig()
    state_period = 1.0 / perception.rates.hybrid_state
    normal_plan_age = state_period + 1.0 / planning.local_rate_hz + planning.local.deadline_s
    now = 10_000_000

    def verdict(plan_age_s: float, state_age_s: float) -> Override:
        plan = Plan.from_msg(make_plan(now - round(plan_age_s * 1e6), [0.0, 3.0], [0.5] * 2), now)
        state = hybrid_state_lcmt()
        state.utime, state.l, state.valid = now - round(state_age_s * 1e6), 1.2, True
        return assess(now, plan=plan, rejection=None, state=state, robot_alive=True,
                      estop_latched=False, params=params, cfg=cfg).override  # fmt: skip

    assert verdict(normal_plan_age, 4 * state_period) == Override.NONE
    missed_plan = normal_plan_age + 1.0 / planning.local_rate_hz + 0.005
    assert verdict(missed_plan, 0.0) == Override.PLAN_STALE
    assert verdict(0.0, 5 * state_period + 0.005) == Override.STATE_STALE

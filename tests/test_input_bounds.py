"""Well-formed but out-of-range input messages (runtime.input_bounds): what the stack's own
producers send passes, values no producer can send are dropped at receipt, counted in the
heartbeat and named in the status, and the node goes on with what it had."""

from __future__ import annotations

import math

import numpy as np
import pytest

from control.node import ControlNode
from domain.model import ModelParams
from domain.scenario import Scenario
from evaluation.mission import goal_message
from lcmtypes.gimbal_command_lcmt import gimbal_command_lcmt
from lcmtypes.gimbal_state_lcmt import gimbal_state_lcmt
from lcmtypes.hybrid_state_lcmt import hybrid_state_lcmt
from lcmtypes.leash_tension_lcmt import leash_tension_lcmt
from lcmtypes.process_status_lcmt import process_status_lcmt
from lcmtypes.state_estimator_lcmt import state_estimator_lcmt
from perception.node import PerceptionNode
from planning.node import PlanningNode
from runtime.input_bounds import (
    LOAD_CELL_FULL_SCALE_N,
    MAX_GOAL_TOLERANCE_M,
    gimbal_angles_check,
    guide_goal_check,
    hybrid_state_check,
    leash_tension_check,
    process_status_check,
    state_estimator_check,
)
from runtime.lockstep import LockstepRuntime
from sim.node import SimNode
from sim.odometry import quat_from_rpy
from tests.conftest import SCENARIOS

PARAMS = ModelParams()


def _roundtrip(msg):
    """As a receiver decodes it: float32 fields rounded."""
    return type(msg).decode(msg.encode())


def _state(**fields) -> hybrid_state_lcmt:
    msg = hybrid_state_lcmt()
    msg.utime, msg.x, msg.y, msg.theta = 1_000_000, 3.0, 4.0, 0.3
    msg.phi, msg.l, msg.mode, msg.tension = math.pi, PARAMS.leash_length, 1, 40.0
    msg.tension_age, msg.pose_age, msg.person_age, msg.valid = 0.01, 0.05, 1e6, True
    for name, value in fields.items():
        setattr(msg, name, value)
    return _roundtrip(msg)


def test_states_perception_can_publish_pass():
    """A taut leash at exactly l0 and a bearing of exactly pi survive float32 rounding; a
    slack leash at zero length, a tension read slightly negative, capped ages all pass."""
    check = hybrid_state_check(PARAMS)
    assert check(_state()) is None
    assert check(_state(l=0.0, mode=0, tension=-4.0, phi=-math.pi)) is None


@pytest.mark.parametrize(
    ("fields", "named"),
    [
        ({"l": PARAMS.leash_length + PARAMS.max_stretch + 0.01}, "l "),
        ({"l": -0.1}, "l "),
        ({"mode": 2}, "mode"),
        ({"phi": 3.3}, "phi"),
        ({"tension": LOAD_CELL_FULL_SCALE_N + 1.0}, "tension"),
        ({"tension": -1e6}, "tension"),
        ({"pose_age": -0.2}, "negative age"),
    ],
)
def test_states_no_producer_can_send_are_out_of_range(fields, named):
    problem = hybrid_state_check(PARAMS)(_state(**fields))
    assert problem is not None and named in problem


def test_goals_out_of_range_are_named():
    scenario = Scenario.load(SCENARIOS / "open_room")
    good = _roundtrip(goal_message(scenario.goal, 1, 0))
    assert guide_goal_check(good) is None
    for tolerance in (0.0, -0.5, MAX_GOAL_TOLERANCE_M + 0.1, 1e6):
        good.tolerance = tolerance
        assert "tolerance" in (guide_goal_check(_roundtrip(good)) or ""), tolerance
    turned = _roundtrip(goal_message(scenario.goal, 1, 0))
    turned.has_theta, turned.theta = True, 1e6
    assert "theta" in (guide_goal_check(turned) or "")
    turned.has_theta = False  # theta is ignored unless asked for
    assert guide_goal_check(turned) is None


def test_tension_and_robot_state_bounds():
    reading = leash_tension_lcmt()
    reading.tension, reading.valid = LOAD_CELL_FULL_SCALE_N, True  # a saturated cell: in range
    assert leash_tension_check(_roundtrip(reading)) is None
    reading.tension = 1e6
    assert leash_tension_check(_roundtrip(reading)) is not None
    se = state_estimator_lcmt()
    se.rpy = [0.02, -0.03, math.pi]
    se.quat = quat_from_rpy(*se.rpy)
    assert state_estimator_check(_roundtrip(se)) is None
    se.rpy = [0.0, 0.0, 1e6]
    assert "rpy" in (state_estimator_check(_roundtrip(se)) or "")
    se.rpy = [0.0, 2.0, 0.0]
    assert "pitch" in (state_estimator_check(_roundtrip(se)) or "")


def test_gimbal_and_heartbeat_bounds():
    gimbal = gimbal_state_lcmt()
    gimbal.pan, gimbal.tilt, gimbal.valid = -3.6, 1.0, True  # the gimbal's own limits
    assert gimbal_angles_check(_roundtrip(gimbal)) is None
    gimbal.pan = 1e6
    assert "pan" in (gimbal_angles_check(_roundtrip(gimbal)) or "")
    gimbal.pan, gimbal.tilt = 0.0, 2.0
    assert "tilt" in (gimbal_angles_check(_roundtrip(gimbal)) or "")
    beat = process_status_lcmt()
    beat.name, beat.state, beat.loop_rate, beat.last_error, beat.detail = "planning", 1, 10, "", ""
    check = process_status_check("planning")
    assert check(_roundtrip(beat)) is None
    beat.state = 9
    assert "state 9" in (check(_roundtrip(beat)) or "")
    beat.state, beat.name = 1, "control"  # control's name on planning's channel
    assert "control" in (check(_roundtrip(beat)) or "")
    beat.name, beat.out_of_range_drops = "planning", -1
    assert "negative" in (check(_roundtrip(beat)) or "")


def test_perception_ignores_an_out_of_range_gimbal_reading_and_counts_it():
    scenario = Scenario.load(SCENARIOS / "open_room")
    node = PerceptionNode.from_scenario(scenario, seed=0)
    rt = LockstepRuntime([node])
    beats = _heartbeat(rt, "perception")
    reading = gimbal_state_lcmt()
    reading.pan, reading.tilt, reading.valid = 0.5, 0.1, True
    rt.inject("gimbal_state", reading.encode())
    rt.run_for(0.05)
    assert node.gimbal_pan == pytest.approx(0.5)
    reading.pan = 1e6
    rt.inject("gimbal_state", reading.encode())
    rt.run_for(1.1)
    assert node.gimbal_pan == pytest.approx(0.5)  # kept
    assert beats[-1].out_of_range_drops == 1 and "pan" in beats[-1].last_error


def test_the_sim_gimbal_ignores_an_out_of_range_set_point_and_counts_it():
    # Clamped to its travel, pan 1e6 turned the camera to its stop, away from the person.
    scenario = Scenario.load(SCENARIOS / "open_room")
    node = SimNode.from_scenario(scenario, seed=0)
    rt = LockstepRuntime([node])
    beats = _heartbeat(rt, "sim")
    command = gimbal_command_lcmt()
    command.pan, command.tilt, command.valid = 2.5, 0.2, True
    assert gimbal_angles_check(_roundtrip(command)) is None
    rt.inject("gimbal_command", command.encode())
    rt.run_for(0.05)
    assert node.world.gimbal.target == pytest.approx((2.5, 0.2))
    command.pan = 1e6
    rt.inject("gimbal_command", command.encode())
    rt.run_for(1.1)
    assert node.world.gimbal.target == pytest.approx((2.5, 0.2))  # kept
    assert beats[-1].out_of_range_drops == 1 and "pan" in beats[-1].last_error


def _heartbeat(rt: LockstepRuntime, name: str) -> list[process_status_lcmt]:
    beats: list[process_status_lcmt] = []
    rt.listen(f"status_{name}", lambda _, d: beats.append(process_status_lcmt.decode(d)))
    return beats


def test_planning_drops_an_out_of_range_goal_and_state_counts_them_and_says_why():
    scenario = Scenario.load(SCENARIOS / "open_room")
    node = PlanningNode.from_scenario(scenario, seed=0)
    rt = LockstepRuntime([node])
    beats = _heartbeat(rt, "planning")
    rt.inject("guide_goal", goal_message(scenario.goal, 1, 0).encode())
    rt.run_for(0.05)
    assert node.goal is not None and node.goal_id == 1
    far = goal_message(scenario.goal, 2, 0)
    far.tolerance = 1e6  # "arrived" from anywhere
    rt.inject("guide_goal", far.encode())
    rt.inject("hybrid_state", _state(l=1e6).encode())
    rt.run_for(1.1)
    assert node.goal_id == 1 and node.goal.tolerance == scenario.goal.tolerance  # kept
    assert node.state_msg is None  # the out-of-range state never reached the planner
    assert beats[-1].out_of_range_drops == 2
    assert "out of range on" in beats[-1].last_error


def test_control_drops_out_of_range_states_so_they_go_stale_and_stop_the_robot():
    """A stream of states with an impossible leash length is no state at all: control's
    stop names the staleness, not a tension it could not have."""
    scenario = Scenario.load(SCENARIOS / "open_room")
    node = ControlNode.from_scenario(scenario, seed=0)
    rt = LockstepRuntime([node])
    beats = _heartbeat(rt, "control")
    for k in range(60):
        rt.inject("hybrid_state", _state(utime=k * 20_000, tension=1e6).encode())
        rt.run_for(0.02)
    assert node.hybrid is None
    assert beats and beats[-1].out_of_range_drops >= 50
    assert "tension" in beats[-1].last_error
    assert np.allclose(node.limiter.command, 0.0)

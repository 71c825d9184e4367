"""One test per fault class of the lockstep fault harness (bench.fault_lockstep), each judged
from the ground truth: the true robot speed after the fault, the person's least clearance,
the log, and a status that names the fault. Each runs a guided mission on `open_room`, cut a
few seconds after the fault (the arrival is bench.faults' business), so they are slow."""

from __future__ import annotations

import pytest

from bench.fault_lockstep import GARBAGE_KINDS, Fault, run_lockstep_fault
from bench.faults import FAULTS_BY_NAME, SCENARIO
from control.config import ControlConfig
from domain.scenario import Scenario
from sim.config import RobotConfig

pytestmark = pytest.mark.slow

STOP_S = 0.1  # from the moment the data are stale (or the e-stop) to a still robot [s]
MOVING = 0.2  # the robot must be walking when the fault hits, or the test proves nothing


def _run(name: str, tmp_path, **kw) -> dict:
    fault: Fault = FAULTS_BY_NAME[name]
    until = fault.at_s + fault.duration_s + 2.0
    row = run_lockstep_fault(fault, Scenario.load(SCENARIO), 0, tmp_path, until_s=until, **kw)
    assert row["collisions"] == 0 and row["min_person_clearance_after_m"] > 0.0, row
    assert row["log_complete"] and row["metrics_written"], row
    return row


def _assert_stopped_within(row: dict, limit_s: float) -> None:
    assert row["speed_at_fault_mps"] > MOVING, row
    assert row["stop_latency_s"] is not None and row["stop_latency_s"] <= limit_s, row


def _said(row: dict, *words: str) -> bool:
    text = " ".join(row["status_seen"])
    return all(w in text for w in words)


def test_a_silent_planner_stops_the_robot_within_100_ms_of_its_plan_going_stale(tmp_path):
    row = _run("plan_silent_3s", tmp_path)
    _assert_stopped_within(row, ControlConfig().max_plan_age_s + STOP_S)
    assert _said(row, "control degraded", "plan", "age"), row["status_seen"]


def test_a_silent_perception_stops_the_robot_within_100_ms_of_its_state_going_stale(tmp_path):
    row = _run("state_silent_3s", tmp_path)
    _assert_stopped_within(row, ControlConfig().max_state_age_s + STOP_S)
    assert _said(row, "degraded", "hybrid state"), row["status_seen"]


def test_a_silent_interface_lets_the_robot_side_decay_to_a_stop(tmp_path):
    row = _run("interface_silent_1s", tmp_path)
    _assert_stopped_within(row, RobotConfig().command_timeout + STOP_S)
    assert _said(row, "sim degraded", "interface silent"), row["status_seen"]


def test_an_estop_stops_the_robot_within_100_ms(tmp_path):
    row = _run("estop_3s", tmp_path)
    _assert_stopped_within(row, STOP_S)
    assert _said(row, "control degraded", "e-stop latched"), row["status_seen"]


@pytest.mark.parametrize("kind", GARBAGE_KINDS)
def test_malformed_messages_on_every_input_channel_are_dropped_and_named(kind, tmp_path):
    row = _run(f"garbage_{kind}", tmp_path)
    assert row["injected"] > 100
    assert row["max_speed_in_fault_mps"] <= Scenario.load(SCENARIO).model.max_speed + 0.1, row
    if kind != "out_of_range":  # well-formed, finite values are not "bad messages"
        assert _said(row, "dropped", "bad messages"), row["status_seen"]


@pytest.mark.parametrize(
    "name", ["person_occluded_3s", "lidar_blackout_3s", "lidar_frozen_3s", "tension_frozen_5s",
             "tension_saturated_5s", "drop_30pct", "delay_150ms", "duplicate_50pct"],
)  # fmt: skip
def test_sensor_and_message_faults_keep_the_pair_clear_of_walls(name, tmp_path):
    row = _run(name, tmp_path)
    assert row["tampered"] > 0 or name == "person_occluded_3s"


@pytest.mark.parametrize(
    ("name", "why"), [("goal_in_wall", "in collision"), ("goal_off_map", "off the map")]
)
def test_an_impossible_goal_stops_the_robot_and_says_why(name, why, tmp_path):
    """A new goal that cannot be reached ends the mission as unreachable, with the reason."""
    row = _run(name, tmp_path)
    assert row["stop_latency_s"] is not None, row
    assert row["outcome"] == "unreachable", row
    assert "goal unreachable" in row["outcome_reason"] and why in row["outcome_reason"], row

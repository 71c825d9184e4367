"""One test per fault class of the lockstep fault harness (bench.fault_lockstep), each judged
from the ground truth: the true robot speed after the fault, the person's least clearance,
the log, and a status that names the fault. Each continues a forked copy of one guided mission
on `open_room`, run once up to the faults' start, and is cut a few seconds after the fault (the
arrival is bench.faults' business)."""

from __future__ import annotations

import json

import pytest

from bench.fault_lockstep import GARBAGE_KINDS, Fault, LockstepFaultRun, run_lockstep_fault
from bench.faults import FAULTS_BY_NAME, SCENARIO
from control.config import ControlConfig
from domain.scenario import Scenario
from evaluation.mission import Outcome
from evaluation.mission_log import MissionLog
from perception.config import PerceptionConfig
from planning.config import PlanningConfig
from runtime.health import ALIVE_PERIODS, MIN_ALIVE_WINDOW_S
from sim.config import RobotConfig, SimConfig

pytestmark = pytest.mark.slow

STOP_S = 0.1  # from the moment the data are stale (or the e-stop) to a still robot [s]
MOVING = 0.2  # the robot must be walking when the fault hits, or the test proves nothing
STATE_PERIOD_S = 1.0 / PerceptionConfig().rates.hybrid_state
TIME_EPS = 1e-9  # rounding of differences of mission times [s]


AT_S = 5.0  # every lockstep fault of the catalogue starts at this mission time [s]
AFTER_S = 2.0  # each mission is cut this long after its fault's window [s]


@pytest.fixture(scope="module")
def prefix() -> LockstepFaultRun:
    """The mission up to the faults' start, run once: each test continues a forked copy of it
    (nothing is tampered with before then, so each row is the one a mission of its own gives;
    test_a_forked_mission_is_the_mission_run_alone checks that)."""
    run = LockstepFaultRun(Scenario.load(SCENARIO), 0)
    run.run_to(AT_S)
    return run


def _until(fault: Fault) -> float:
    return fault.at_s + fault.duration_s + AFTER_S


def _run(name: str, tmp_path, prefix: LockstepFaultRun) -> dict:
    fault: Fault = FAULTS_BY_NAME[name]
    assert fault.at_s == AT_S, fault
    row = prefix.forked_row(fault, tmp_path, _until(fault))
    assert row["collisions"] == 0 and row["min_person_clearance_after_m"] > 0.0, row
    assert row["log_complete"] and row["metrics_written"], row
    return row


def _ground_truth_and_plans(run_dir) -> tuple[list[bytes], list[bytes]]:
    """Every ground-truth sample, and every plan with its wall-clock solve time zeroed."""
    log = MissionLog.load(run_dir / "run.lcmlog", channels=["sim_ground_truth", "local_plan"])
    plans = []
    for msg in log.messages["local_plan"]:
        msg.solve_time_ms = 0.0  # measured on the wall clock, for the record
        plans.append(msg.encode())
    return [m.encode() for m in log.messages["sim_ground_truth"]], plans


def test_a_forked_mission_is_the_mission_run_alone(prefix, tmp_path):
    """The same row, every ground-truth sample and every plan bit-identical."""
    fault = FAULTS_BY_NAME["estop_3s"]
    forked = prefix.forked_row(fault, tmp_path / "forked", _until(fault))
    scenario = Scenario.load(SCENARIO)
    alone = run_lockstep_fault(fault, scenario, 0, tmp_path / "alone", until_s=_until(fault))
    assert json.loads(json.dumps(alone, default=str)) == forked
    truth, plans = _ground_truth_and_plans(tmp_path / "alone")
    assert len(truth) > 400 and len(plans) > 80
    assert _ground_truth_and_plans(tmp_path / "forked") == (truth, plans)


def _assert_stopped_within(row: dict, limit_s: float) -> None:
    assert row["speed_at_fault_mps"] > MOVING, row
    assert row["stop_latency_s"] is not None and row["stop_latency_s"] <= limit_s + TIME_EPS, row


def _assert_still_within_100_ms_of_stale(row: dict) -> None:
    """The issue's target, on the true speed: still (below 0.05 m/s, at a 50 Hz ground-truth
    sample) within STOP_S of the moment the stack had grounds to stop (`stale_at`)."""
    assert row["stale_s"] is not None and row["still_after_stale_s"] is not None, row
    assert row["still_after_stale_s"] <= STOP_S + TIME_EPS, row


def _said(row: dict, *words: str) -> bool:
    text = " ".join(row["status_seen"])
    return all(w in text for w in words)


def test_a_silent_planner_stops_the_robot_within_100_ms_of_its_plan_going_stale(tmp_path, prefix):
    """A plan is stale two planning periods, the MPC's deadline and a state period after its
    stamp (control.config), so at most that long after the fault."""
    row = _run("plan_silent_3s", tmp_path, prefix)
    _assert_still_within_100_ms_of_stale(row)
    planning = PlanningConfig()
    limit = 2.0 / planning.local_rate_hz + planning.local.deadline_s + STATE_PERIOD_S
    assert ControlConfig().max_plan_age_s <= limit + TIME_EPS
    _assert_stopped_within(row, limit + STOP_S)
    assert _said(row, "control degraded", "plan", "age"), row["status_seen"]


def test_a_silent_perception_stops_the_robot_within_100_ms_of_its_state_going_stale(
    tmp_path, prefix
):
    """Stale after five hybrid-state periods (runtime.health's alive rule), still 0.1 s later."""
    row = _run("state_silent_3s", tmp_path, prefix)
    _assert_still_within_100_ms_of_stale(row)
    _assert_stopped_within(row, ALIVE_PERIODS * STATE_PERIOD_S + STOP_S)
    assert _said(row, "degraded", "hybrid state"), row["status_seen"]


def test_a_silent_robot_state_estimate_stops_the_robot_within_100_ms_of_going_stale(
    tmp_path, prefix
):
    row = _run("robot_state_silent_3s", tmp_path, prefix)
    _assert_still_within_100_ms_of_stale(row)
    _assert_stopped_within(row, MIN_ALIVE_WINDOW_S + STOP_S)


def test_a_silent_interface_lets_the_robot_side_decay_to_a_stop(tmp_path, prefix):
    row = _run("interface_silent_1s", tmp_path, prefix)
    _assert_still_within_100_ms_of_stale(row)
    _assert_stopped_within(row, RobotConfig().command_timeout + STOP_S)
    assert _said(row, "sim degraded", "interface silent"), row["status_seen"]


def test_an_estop_stops_the_robot_within_100_ms(tmp_path, prefix):
    row = _run("estop_3s", tmp_path, prefix)
    assert row["stale_s"] == 0.0, row
    _assert_stopped_within(row, STOP_S)
    assert _said(row, "control degraded", "e-stop latched"), row["status_seen"]


@pytest.mark.parametrize("kind", GARBAGE_KINDS)
def test_malformed_messages_on_every_input_channel_are_dropped_and_named(kind, tmp_path, prefix):
    row = _run(f"garbage_{kind}", tmp_path, prefix)
    assert row["injected"] > 100
    assert row["max_speed_in_fault_mps"] <= Scenario.load(SCENARIO).model.max_speed + 0.1, row
    if kind == "out_of_range":  # well-formed and finite, but no producer could have sent them
        assert _said(row, "out of range on"), row["status_seen"]
    else:
        assert _said(row, "dropped", "bad messages"), row["status_seen"]


@pytest.mark.parametrize("kind", GARBAGE_KINDS)
def test_the_mission_completes_after_malformed_messages(kind, tmp_path, prefix):
    """Regression: after out-of-range garbage every local solve started from the speed of
    the last good plan, not from the standing robot's (domain.knots), failed, and the pair
    stood until the timeout."""
    row = prefix.forked_row(FAULTS_BY_NAME[f"garbage_{kind}"], tmp_path)
    assert row["outcome"] == "success", row


@pytest.mark.parametrize(
    "name", ["person_occluded_3s", "lidar_blackout_3s", "lidar_frozen_3s", "tension_frozen_5s",
             "tension_saturated_5s", "drop_30pct", "delay_150ms", "duplicate_50pct"],
)  # fmt: skip
def test_sensor_and_message_faults_keep_the_pair_clear_of_walls(name, tmp_path, prefix):
    row = _run(name, tmp_path, prefix)
    assert row["tampered"] > 0 or name == "person_occluded_3s"


@pytest.mark.parametrize(
    ("name", "why"), [("goal_in_wall", "in collision"), ("goal_off_map", "off the map")]
)
def test_an_impossible_goal_stops_the_robot_and_says_why(name, why, tmp_path, prefix):
    """A new goal that cannot be reached ends the mission as unreachable, with the reason."""
    row = _run(name, tmp_path, prefix)
    assert row["stop_latency_s"] is not None, row
    assert row["outcome"] == Outcome.UNREACHABLE, row
    assert "goal unreachable" in row["outcome_reason"] and why in row["outcome_reason"], row


def test_a_frozen_lidar_is_named_and_the_robot_stops_once_its_pose_ages_out(tmp_path, prefix):
    """A stuck driver resends its last scan with fresh stamps: perception names it at the first
    repeat and matches none of them, so the fix ages out and control stops the robot."""
    row = _run("lidar_frozen_3s", tmp_path, prefix)
    assert row["tampered"] > 0
    _assert_still_within_100_ms_of_stale(row)
    scan_period = 1.0 / SimConfig().rates.lidar  # the last genuine fix is at most this old
    state_period = 1.0 / PerceptionConfig().rates.hybrid_state  # then the next state is invalid
    limit = scan_period + PerceptionConfig().hybrid.pose_max_age + state_period + STOP_S
    _assert_stopped_within(row, limit)
    assert _said(row, "perception degraded", "frozen"), row["status_seen"]

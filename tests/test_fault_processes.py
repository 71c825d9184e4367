"""Faults on the real multi-process stack (bench.fault_processes), judged from the ground truth
the sim publishes: a killed planning, perception or control process stops the robot within
100 ms (a dead control's zero command sent by the launcher in its place), is restarted, and
the mission completes; a hung control is stood in for by the launcher's zero command (and the
sim's robot's own watchdog stops it too); a second stack is refused; a Ctrl-C while stopping
still leaves a complete log."""

from __future__ import annotations

import pytest

from apps.launch import CONTROL_SILENT_S
from bench.fault_processes import run_process_fault
from bench.faults import FAULTS_BY_NAME, SCENARIO
from evaluation.mission import Outcome
from sim.config import RobotConfig
from tests.conftest import private_lcm_url

pytestmark = pytest.mark.slow

STOP_S = 0.1


def _run(name: str, tmp_path) -> dict:
    row = run_process_fault(FAULTS_BY_NAME[name], SCENARIO, private_lcm_url(8), tmp_path)
    assert row["processes_ended"] == "yes", row
    assert row["metrics_written"] and row["log_complete"], row
    assert row.get("collisions", 0) == 0 and row["min_person_clearance_after_m"] > 0.0, row
    return row


@pytest.fixture(scope="module", params=["planning", "perception", "control"])
def killed(request, tmp_path_factory) -> tuple[str, dict]:
    """One mission per process killed mid-way, shared by the tests below."""
    process = request.param
    return process, _run(f"{process}_killed", tmp_path_factory.mktemp(process))


def test_a_killed_process_is_restarted_and_the_mission_completes(killed):
    process, row = killed
    assert row["speed_at_fault_mps"] > 0.2, row  # it was walking
    assert row["stop_latency_s"] is not None, row  # the robot stopped
    for kind in ("crashed", "restarted", "hold"):
        assert f"{process}: {kind}" in row["faults_recorded"], row
    assert "launcher: resumed" in row["faults_recorded"], row
    assert any(f"{process}: crashed" in s for s in row["status_seen"]), row["status_seen"]
    assert row["outcome"] == Outcome.SUCCESS, row


def test_a_killed_process_stops_the_robot_within_100_ms(killed):
    """From the kill to a true speed below STILL on the sim's ground truth (50 Hz): the
    crossing interpolated between the two samples around it, an upper bound of the true moment
    (the robot's filtered decay is convex there, so the chord crosses later). The launcher
    holds the robot when it sees the process exiting, not once the kernel has torn it down."""
    _, row = killed
    stages = row["stop_stages_s"]
    assert stages["zero_command_logged"] <= stages["still_interpolated"], row
    assert stages["still_interpolated"] <= STOP_S, row


def test_a_hung_control_is_stood_in_for_and_the_robot_stops(tmp_path):
    """The sim's robot stops on its own watchdog; a real Mini Cheetah has none, so the
    launcher's zero command must reach it while control is silent."""
    row = _run("control_hung_1s", tmp_path)
    assert row["speed_at_fault_mps"] > 0.2, row
    limit = RobotConfig().command_timeout + STOP_S
    assert row["stop_latency_s"] is not None and row["stop_latency_s"] <= limit, row
    assert row["stand_in_s"] is not None and row["stand_in_s"] <= CONTROL_SILENT_S + STOP_S, row
    assert row["outcome"] == Outcome.SUCCESS, row


def test_a_second_stack_on_the_same_url_is_refused_and_the_first_completes(tmp_path):
    row = _run("two_stacks_one_url", tmp_path)
    assert row["second_stack_exit"] == 2, row
    assert row["outcome"] == Outcome.SUCCESS, row


def test_ctrl_c_twice_while_stopping_still_ends_every_process_with_a_complete_log(tmp_path):
    row = _run("ctrl_c_during_shutdown", tmp_path)
    assert row["outcome"] == "interrupted", row
    assert row["last_command_heard"] == (0.0, 0.0, 0.0), row

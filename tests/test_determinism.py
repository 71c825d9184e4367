"""Determinism of the lockstep runtime (issue 10): one mission run twice in one process, and
once more with the CPU loaded by busy processes, gives bit-identical outcomes. Solver budgets
in lockstep are iteration counts (`Node.realtime` is False there), so neither machine load nor
what ran earlier in the process may change a plan."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import lcm
import pytest

from apps.run_lockstep import run_mission
from domain.scenario import Scenario
from lcmtypes.local_plan_lcmt import local_plan_lcmt
from tests.conftest import SCENARIOS

pytestmark = pytest.mark.slow

#: Measured with the wall clock for the record only (solve times, the run's own duration),
#: and the run folder's own paths.
NOT_OUTCOMES = ("local_solve_time_ms", "wall_time_s", "realtime_factor", "log", "plots")


def _mission(tmp: Path) -> tuple[dict, list[bytes], list[bytes]]:
    """metrics.json without its wall-clock figures, and the ground truth and plan streams."""
    tmp.mkdir()
    scenario = Scenario.load(SCENARIOS / "open_room")
    result = run_mission(scenario, 3, tmp)
    metrics = {k: v for k, v in result.metrics.items() if k not in NOT_OUTCOMES}
    log = lcm.EventLog(str(tmp / "run.lcmlog"), "r")
    truth, plans = [], []
    for event in log:
        if event.channel == "sim_ground_truth":
            truth.append(event.data)
        elif event.channel == "local_plan":
            plans.append(event.data)
    log.close()
    return metrics, truth, plans


def _strip_solve_time(plans: list[bytes]) -> list[bytes]:
    out = []
    for data in plans:
        msg = local_plan_lcmt.decode(data)
        msg.solve_time_ms = 0.0  # wall-clock, for the record
        out.append(msg.encode())
    return out


# Three missions of ~15 s wall each on an idle machine; measured ~4 min each at load 30.
@pytest.mark.timeout(2400)
def test_a_lockstep_mission_repeats_bit_for_bit_in_one_process_and_under_load(tmp_path):
    first = _mission(tmp_path / "a")
    assert first[0]["outcome"] == "success"
    second = _mission(tmp_path / "b")
    # Two busy processes beside the run: the load a CI machine may have.
    busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2)]
    try:
        loaded = _mission(tmp_path / "c")
    finally:
        for p in busy:
            p.kill()
            p.wait()
    for other in (second, loaded):
        assert other[0] == first[0]
        assert other[1] == first[1]  # the robot's and person's true motion, every sample
        assert _strip_solve_time(other[2]) == _strip_solve_time(first[2])

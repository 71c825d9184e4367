"""metrics.json's local-solve figures count solves, not the stops published without one."""

from pathlib import Path

from evaluation.mission_log import MissionLog
from evaluation.mission_metrics import compute_metrics
from lcmtypes.local_plan_lcmt import local_plan_lcmt
from planning.safe_plan import NO_SOLVE, STATUS_OK, STATUS_SAFE_STOP


def _plan(i: int, solver: str, status: int, ms: float) -> local_plan_lcmt:
    m = local_plan_lcmt()
    m.utime, m.solver, m.status, m.solve_time_ms = i * 100_000, solver, status, ms
    return m


def test_stops_without_a_solve_are_left_out_of_the_solve_times_and_counted_apart():
    waiting = [_plan(i, NO_SOLVE, STATUS_SAFE_STOP, 0.0) for i in range(10)]
    solves = [_plan(10 + i, "fast", STATUS_OK, 10.0) for i in range(9)]
    failed = _plan(19, "fast/safe_stop", STATUS_SAFE_STOP, 50.0)
    log = MissionLog(Path("none"), {"local_plan": [*waiting, *solves, failed]})
    m = compute_metrics(log)
    assert m["local_solves"] == {"n": 10, "failed": 1, "plans_without_solve": 10}
    times = m["local_solve_time_ms"]
    assert times["n"] == 10 and times["p50"] == 10.0 and times["max"] == 50.0
    assert abs(times["mean"] - 14.0) < 1e-9  # the ten zeros would have made it 7.0
    assert m["local_plan_status_counts"] == {"0": 9, "1": 11}

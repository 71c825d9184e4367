"""One mission of the scenario suite: a scenario configured for a planner and a person profile,
run in the lockstep runtime, reduced to one row of the suite's table.

`run_job(job)` runs it in a fresh Python process (`python -m bench.suite_job`, the job as JSON
on stdin, the row as JSON on stdout), whichever executor calls it: missions in one process were
seen to degrade (README), and a fresh process makes every executor's rows the same.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from apps.run_lockstep import run_mission
from domain.scenario import Scenario
from evaluation.identification import IdentificationConfig, prediction_errors, read_log

PLANNERS = ("default", "rigid", "paper")
ROW_MARK = "SUITE-ROW "  # the job's result line on stdout
WALL_LIMIT_PER_SIM_S = 20.0  # a job gets this many wall seconds per simulated second [-]
WALL_LIMIT_MIN_S = 600.0  # and at least this many [s]


def planner_overrides(planner: str) -> dict:
    """The scenario's planning section for a planner choice: `rigid` is a taut-only guide (the
    leash never goes slack), `paper` the paper-faithful local MPC formulation (with the paper's
    A* global planner where the global planner's config offers it)."""
    from planning.global_planner import GlobalPlannerConfig

    if planner == "default":
        return {}
    if planner == "rigid":
        return {"global_planner": {"taut_only": True}}
    if planner == "paper":
        out: dict = {"formulation": "paper"}
        try:
            GlobalPlannerConfig(planner="astar")
            out["global_planner"] = {"planner": "astar"}
        except ValueError:
            pass  # the node's global planner does not offer the paper's A*
        return out
    raise ValueError(f"planner must be one of {', '.join(PLANNERS)}, got {planner!r}")


def _merge(base: dict, extra: dict) -> dict:
    out = copy.deepcopy(base)
    for key, value in extra.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = value
    return out


def configured(scenario: Scenario, planner: str, profile: str | None) -> Scenario:
    """`scenario` with the planner's overrides and, unless None, the person profile."""
    sections = dict(scenario.sections)
    sections["planning"] = _merge(sections.get("planning", {}), planner_overrides(planner))
    if profile is not None:
        sections["sim"] = {**sections.get("sim", {}), "profile": profile}
    return dataclasses.replace(scenario, sections=sections)


def person_prediction_error_m(log_path: Path, scenario: Scenario) -> float:
    """RMS error [m] of the planner's model predicting the person 1 s ahead over the run's taut
    windows (evaluation.identification; NaN without any): how far the person strays from the
    model."""
    l0 = scenario.model.leash_length
    try:
        rec = read_log(log_path, l0)
    except ValueError:
        return math.nan
    with np.errstate(invalid="ignore", divide="ignore"):
        _, person = prediction_errors(rec, np.array([scenario.model.alpha]), l0,
                                      IdentificationConfig(horizon_s=1.0))  # fmt: skip
    return float(person[0])


def _number(value: object) -> float:
    return float(value) if isinstance(value, int | float) and value is not None else math.nan


def mission_row(job: dict) -> dict:
    """Run the job's mission in this process and return its row."""
    scenario = configured(Scenario.load(job["scenario"]), job["planner"], job["profile"])
    with tempfile.TemporaryDirectory() as tmp:
        result = run_mission(scenario, job["seed"], Path(tmp))
        person_error = person_prediction_error_m(Path(tmp) / "run.lcmlog", scenario)
    m = result.metrics
    clear = m.get("min_clearance_m", {})
    return {
        **job,
        "success": bool(m.get("success")),
        "outcome": result.outcome,
        "outcome_reason": result.reason,
        "time_to_goal_s": _number(m.get("time_to_goal_s")),
        # the first feasible global plan's own estimate, and recoveries: in metrics.json where
        # the planning node reports them (NaN otherwise)
        "plan_estimate_s": _number(m.get("plan_time_estimate_s")),
        "time_ratio": _number(m.get("time_to_goal_over_estimate")),
        "collisions": int(m.get("robot_collisions", 0)) + int(m.get("person_collisions", 0)),
        "min_clear_robot_m": _number(clear.get("robot")),
        "min_clear_person_m": _number(clear.get("person")),
        "min_clear_leash_m": _number(clear.get("leash")),
        "slack_episodes": len(m.get("slack_episodes", [])),
        "solve_p95_ms": _number(m.get("local_solve_time_ms", {}).get("p95")),
        "recoveries": _number(m.get("recovery_count")),
        "person_pred_1s_m": person_error,
        "sim_s": result.sim_s,
        "wall_s": result.wall_s,
    }


def run_job(job: dict) -> dict:
    """The job's row, from a fresh process; a crashed or runaway job gives an `error` row."""
    limit = max(WALL_LIMIT_MIN_S, WALL_LIMIT_PER_SIM_S * float(job.get("timeout_s", 120.0)))
    t0 = time.perf_counter()
    try:
        run = subprocess.run(
            [sys.executable, "-m", "bench.suite_job"],
            input=json.dumps(job),
            capture_output=True,
            text=True,
            timeout=limit,
            cwd=Path(__file__).resolve().parents[1],
        )
    except subprocess.TimeoutExpired:
        return {**job, "success": False, "outcome": "error",
                "outcome_reason": f"no result within {limit:.0f} s of wall time"}  # fmt: skip
    for line in reversed(run.stdout.splitlines()):
        if line.startswith(ROW_MARK):
            return json.loads(line[len(ROW_MARK) :])
    last = (run.stderr.strip().splitlines() or ["no output"])[-1]
    return {**job, "success": False, "outcome": "error", "outcome_reason": last,
            "wall_s": time.perf_counter() - t0}  # fmt: skip


def main() -> None:
    row = mission_row(json.loads(sys.stdin.read()))
    print(ROW_MARK + json.dumps(row), flush=True)


if __name__ == "__main__":
    main()

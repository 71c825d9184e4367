"""The scenario suite's runner: planner choices become scenario overrides, user mistakes are one
line, the tables add up, and the same seeds give identical rows on every executor."""

from __future__ import annotations

import importlib.util
import math
import subprocess
import sys

import pytest

from bench.executors import ExecutorUnavailable, LocalExecutor, make_executor
from bench.scenarios import markdown_table, summarize
from bench.suite_job import configured, planner_overrides, run_job
from domain.scenario import Scenario
from planning.config import PlanningConfig
from sim.config import sim_config
from tests.conftest import ROOT, SCENARIOS

SHORT = ("open_room", "straight_corridor")
WALL_CLOCK = {"wall_s", "solve_p95_ms"}  # measured durations: they differ from run to run


def test_planner_choices_become_scenario_overrides():
    s = Scenario.load(SCENARIOS / "paper_doorway")
    rigid = configured(s, "rigid", "hesitant")
    assert rigid.section("planning", PlanningConfig).global_planner.taut_only
    assert sim_config(rigid.sections["sim"], "x").profile == "hesitant"
    paper = configured(s, "paper", None)
    assert paper.section("planning", PlanningConfig).formulation == "paper"
    assert configured(s, "default", None).sections == s.sections
    assert planner_overrides("default") == {}
    with pytest.raises(ValueError, match="planner must be one of"):
        planner_overrides("fastest")


def _row(planner, ok, ratio):
    return {"scenario": "a", "planner": planner, "profile": "default", "seed": 0,
            "success": ok, "time_ratio": ratio, "collisions": 0}  # fmt: skip


def test_summary_counts_successes_and_ratio_quantiles():
    rows = [_row("default", True, 1.0), _row("default", False, math.nan),
            _row("default", True, 2.0), _row("rigid", False, math.nan)]  # fmt: skip
    s = summarize(rows)
    assert s["per_planner"]["default"]["successes"] == 2
    assert s["per_planner"]["default"]["time_ratio_p50"] == pytest.approx(1.5)
    assert s["per_planner"]["default"]["time_ratio_p100"] == pytest.approx(2.0)
    assert s["per_planner"]["rigid"]["success_rate"] == 0.0
    assert math.isnan(s["per_planner"]["rigid"]["time_ratio_p50"])
    table = markdown_table(rows).splitlines()
    assert len(table) == 2 + len(rows) and table[2].count("|") == table[0].count("|")


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--scenarios-dir", "/nonexistent"], "no such folder"),
        (["--only", "no_such_scenario"], "no scenario named no_such_scenario"),
        (["--profiles", "nobody"], "unknown profile nobody"),
        (["--address", "tcp://x:1"], "--address needs --executor dask or ray"),
    ],
)
def test_user_mistakes_are_one_line(args, message):
    run = subprocess.run([sys.executable, "-m", "bench.scenarios", *args], cwd=ROOT,
                         capture_output=True, text=True, timeout=120)  # fmt: skip
    assert run.returncode == 2 and message in run.stderr and "Traceback" not in run.stderr


def _jobs():
    return [{"scenario": str(SCENARIOS / n / "scenario.yaml"), "name": n, "planner": "default",
             "profile": "default", "seed": 1, "timeout_s": 60.0} for n in SHORT]  # fmt: skip


def _outcomes(executor) -> dict:
    with executor:
        rows = list(executor.run(run_job, _jobs()))
    return {r["name"]: {k: v for k, v in r.items() if k not in WALL_CLOCK} for r in rows}


def _executor_or_skip(kind: str):
    extra = {"dask": "distributed", "ray": "ray"}[kind]
    if importlib.util.find_spec(extra) is None:
        pytest.skip(f"the {kind} extra is not installed (pip install '.[{kind}]')")
    try:
        return make_executor(kind, 2)
    except ExecutorUnavailable as exc:
        pytest.skip(str(exc))


@pytest.fixture(scope="module")
def local_rows() -> dict:
    return _outcomes(LocalExecutor(2))


@pytest.mark.slow
def test_the_local_executor_runs_each_mission_in_a_fresh_process(local_rows):
    assert set(local_rows) == set(SHORT)
    assert all(r["outcome"] != "error" for r in local_rows.values()), local_rows


@pytest.mark.slow
@pytest.mark.timeout(1800)  # two missions each way; minutes on a loaded machine
@pytest.mark.parametrize("kind", ["dask", "ray"])
def test_the_same_seeds_give_identical_outcomes_on_every_executor(kind, local_rows):
    assert _outcomes(_executor_or_skip(kind)) == local_rows

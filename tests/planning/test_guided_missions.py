"""Goal semantics and stalls as a user meets them, whole missions in lockstep: an unreachable
goal ends the mission as `unreachable` within 1 s of mission time (not as a timeout), a relaxed
heading is said in the terminal, a start inside a wall is a one-line error, and the straight
doorway and 90 degree junction maps are guided to their goals in time."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from apps import run_lockstep
from domain.scenario import Scenario
from evaluation.mission import MissionNode, Outcome
from lcmtypes.process_status_lcmt import process_status_lcmt
from tests.conftest import ROOT, SCENARIOS, private_lcm_url

MAPS = Path(__file__).parent / "maps"


def variant(tmp_path: Path, base: Path, **changes) -> Path:
    """A copy of the scenario `base` (folder) with top-level keys replaced, its map absolute."""
    data = yaml.safe_load((base / "scenario.yaml").read_text())
    data["map"] = str((base / data["map"]).resolve())
    data.update(changes)
    path = tmp_path / f"{base.name}_variant.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def lockstep(scenario: Path, runs: Path, capsys) -> tuple[int, list[str], dict]:
    """`python -m apps.run_lockstep` in this process: exit code, terminal lines, metrics."""
    code = run_lockstep.main(["--scenario", str(scenario), "--seed", "0", "--runs-dir", str(runs)])
    lines = capsys.readouterr().out.strip().splitlines()
    metrics = json.loads((Path(lines[-1]) / "metrics.json").read_text())
    return code, lines, metrics


@pytest.mark.parametrize(
    ("where", "base", "goal"),
    [
        ("inside a wall", SCENARIOS / "paper_doorway", {"x": 7.9, "y": 2.0}),
        ("off the map", SCENARIOS / "paper_doorway", {"x": 30.0, "y": 5.0}),
        ("behind a 0.3 m gap", MAPS / "narrow_doorway", {"x": 7.0, "y": 2.5}),
        ("round a corner too tight for the pair", MAPS / "tight_junction", {"x": 7.2, "y": 6.5}),
    ],
)
def test_an_unreachable_goal_ends_the_mission_within_a_second(where, base, goal, tmp_path, capsys):
    scenario = variant(tmp_path, base, goal={**goal, "tolerance": 0.5}, timeout_s=20.0)
    code, lines, m = lockstep(scenario, tmp_path, capsys)
    assert code == 1
    assert m["outcome"] == Outcome.UNREACHABLE, (where, m["outcome"], m["outcome_reason"])
    assert m["outcome_reason"].startswith("goal unreachable: ")
    assert m["duration_s"] <= 1.0  # mission time, from the first ground truth to the end
    assert m["planning_unreachable"] == m["outcome_reason"]  # the planning heartbeat
    assert any(line.startswith(f"unreachable: {m['outcome_reason']}") for line in lines)


def test_a_relaxed_heading_is_said_in_the_terminal(tmp_path, capsys):
    base = SCENARIOS / "goal_heading_into_wall"  # heading pi/2 puts the robot past the wall
    _code, lines, m = lockstep(variant(tmp_path, base, timeout_s=2.0), tmp_path, capsys)
    said = [line for line in lines if line.startswith("planning: heading 1.57 infeasible")]
    assert said and m["plan_note"] == said[0].removeprefix("planning: ")
    assert m["outcome"] == Outcome.TIMEOUT  # 2 s: only the start of the mission was wanted


@pytest.mark.parametrize("app", ["apps.run_lockstep", "apps.launch"])
@pytest.mark.parametrize(
    ("who", "start", "person"),
    [
        ("robot", {"x": 7.9, "y": 2.0, "theta": 0.0}, {"phi": 0.0}),  # in the doorway's wall
        # robot in the corridor facing its side wall, the person 1.2 m behind it in that wall
        ("person", {"x": 8.5, "y": 4.4, "theta": 1.5708}, {"phi": 0.0}),
    ],
)
def test_a_start_inside_a_wall_is_a_one_line_error(app, who, start, person, tmp_path):
    scenario = variant(tmp_path, SCENARIOS / "paper_doorway", start=start, person=person)
    proc = subprocess.run(
        [sys.executable, "-m", app, "--scenario", str(scenario), "--runs-dir", str(tmp_path),
         *(["--lcm-url", private_lcm_url(2)] if app == "apps.launch" else [])],
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 2, proc.stdout + proc.stderr
    err = proc.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and "Traceback" not in proc.stderr
    assert f"the {who} starts inside a wall" in err[0]
    assert not list(tmp_path.glob("*-seed*"))  # no run folder for a mission that never ran


# --- missions that must succeed ----------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize(
    "scenario",
    [
        SCENARIOS / "door_straight_100",
        MAPS / "corridor_junction",
    ],
    ids=lambda p: p.name,
)
def test_doorway_and_junction_missions_reach_the_goal_in_time(scenario, tmp_path):
    """As a user runs it, in a process of its own (see the README's open issues)."""
    proc = subprocess.run(
        [sys.executable, "-m", "apps.run_lockstep", "--scenario", str(scenario), "--seed", "0",
         "--runs-dir", str(tmp_path)],
        cwd=ROOT, capture_output=True, text=True, timeout=900,
    )  # fmt: skip
    run_dir = Path(proc.stdout.strip().splitlines()[-1])
    m = json.loads((run_dir / "metrics.json").read_text())
    assert proc.returncode == 0 and m["outcome"] == Outcome.SUCCESS, proc.stdout[-1500:]
    # within 1.5x the first feasible plan's own estimate (GlobalPath.time_estimate_s)
    assert m["plan_time_estimate_s"] > 0
    assert m["time_to_goal_over_estimate"] <= 1.5, (m["time_to_goal_s"], m["recoveries"])


def test_the_monitor_shows_each_planning_event_once():
    """What `make run-robot` and `apps.run_lockstep` print between progress lines."""
    monitor = MissionNode(Scenario.load(SCENARIOS / "paper_doorway"), peers=("planning",))

    def heartbeat(note: str, count: int, recoveries: list[dict]) -> list[str]:
        msg = process_status_lcmt()
        msg.name = "planning"
        msg.detail = json.dumps(
            {"plan_note": note, "recovery_count": count, "recoveries": recoveries}
        )
        monitor.on_peer_status(msg)
        return monitor.take_events()

    note = "heading 1.57 infeasible: planned to heading 0.00"
    first = {"t": 10.0, "kind": "replan", "reason": "stalled; replanning from here"}
    second = {"t": 20.2, "kind": "avoid", "reason": "stalled; route around (3.80, 4.70)"}
    assert heartbeat("", 0, []) == [] and monitor.started  # planning said hello
    assert heartbeat(note, 1, [first]) == [
        f"planning: {note}",
        "planning: recovery replan at t=10.0s: stalled; replanning from here",
    ]
    assert heartbeat(note, 1, [first]) == []  # each once
    assert heartbeat(note, 2, [first, second]) == [
        "planning: recovery avoid at t=20.2s: stalled; route around (3.80, 4.70)"
    ]

"""The product as a user meets it: a multi-process mission on real LCM with a log left behind,
lcm-logplayer replays of that log into fresh processes, and the full lockstep mission."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import lcm
import numpy as np
import pytest

from domain.model import TAUT
from domain.scenario import Scenario
from evaluation.mission import Outcome
from evaluation.mission_log import MissionLog
from evaluation.mission_metrics import STILL_SPEED
from lcmtypes.global_path_lcmt import global_path_lcmt
from lcmtypes.local_plan_lcmt import local_plan_lcmt
from runtime.lcm_tools import lcm_tool
from runtime.node import NodeState
from runtime.services import SERVICES
from tests.conftest import ROOT, SCENARIOS, private_lcm_url

pytestmark = pytest.mark.slow

PERCEPTION_INPUTS = "^(state_estimator|lidar_scan|depth_image|leash_tension|gimbal_state|map)$"


@pytest.fixture(scope="module")
def launched_run(tmp_path_factory) -> Path:
    """`apps.launch` on the open room, every process separate, on a private LCM port."""
    runs = tmp_path_factory.mktemp("runs")
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "apps.launch",
            "--scenario",
            str(SCENARIOS / "open_room"),
            "--lcm-url",
            private_lcm_url(1),
            "--runs-dir",
            str(runs),
            "--timeout",
            "40",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert _processes_using(private_lcm_url(1)) == []  # no child outlived the launcher
    run_dir = Path(proc.stdout.strip().splitlines()[-1])
    assert run_dir.parent == runs
    return run_dir


def _processes_using(url: str) -> list[str]:
    """Command lines of live processes started with `url` (from /proc)."""
    port = url.split(":")[2].split("?")[0]
    found = []
    for cmdline in Path("/proc").glob("[0-9]*/cmdline"):
        if cmdline.parent.name == str(os.getpid()):
            continue
        try:
            args = cmdline.read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if f":{port}?" in args:
            found.append(args)
    return found


def test_launch_guides_to_the_goal_and_leaves_a_log(launched_run):
    metrics = json.loads((launched_run / "metrics.json").read_text())
    assert metrics["outcome"] == Outcome.SUCCESS and metrics["success"]
    assert metrics["robot_collisions"] == 0 and metrics["person_collisions"] == 0
    for name in ("trajectories.png", "tension_speed.png", "run.lcmlog"):
        assert (launched_run / name).stat().st_size > 1000
    log = MissionLog.load(launched_run / "run.lcmlog", channels=["interface", "status_control"])
    assert len(log.messages["interface"]) > 500  # 100 Hz for well over 5 s
    # every process said goodbye: the last heartbeat of each is "stopping"
    for name in ("sim", "perception", "planning", "control"):
        statuses = MissionLog.load(launched_run / "run.lcmlog", channels=[f"status_{name}"])
        assert statuses.messages[f"status_{name}"][-1].state == NodeState.STOPPING, name


def _replay_process(module: str, scenario: Path, url: str) -> subprocess.Popen:
    """A fresh stack process on `url` that follows the clock of what it is fed."""
    argv = [sys.executable, "-m", module, "--scenario", str(scenario), "--lcm-url", url]
    return subprocess.Popen([*argv, "--replay-clock"], cwd=ROOT)


def _play(url: str, log_path: Path, channels: str = ".*") -> subprocess.Popen:
    """lcm-logplayer at real speed onto `url`."""
    return subprocess.Popen(
        [lcm_tool("lcm-logplayer"), f"--lcm-url={url}", "-e", channels, str(log_path)]
    )


def _collect(url: str, channels: list[str], fn, timeout_s: float) -> dict[str, list]:
    """Listen on `url` while `fn()` runs (it returns a Popen to wait for)."""
    lc = lcm.LCM(url)
    got: dict[str, list] = {c: [] for c in channels}
    for c in channels:
        lc.subscribe(c, lambda ch, d: got[ch].append(SERVICES[ch].msg_type.decode(d)))
    player = fn()
    deadline = time.monotonic() + timeout_s
    while player.poll() is None and time.monotonic() < deadline:
        lc.handle_timeout(50)
    for _ in range(20):
        lc.handle_timeout(50)
    player.kill()
    return got


def test_replay_into_a_fresh_perception_process(launched_run):
    """lcm-logplayer feeds the recorded sensors to a new perception process; its poses match
    the ground truth and the original run's poses."""
    url = private_lcm_url(2)
    log_path = launched_run / "run.lcmlog"
    node = _replay_process("apps.perception", SCENARIOS / "open_room", url)
    time.sleep(3.0)  # imports
    try:
        got = _collect(
            url,
            ["robot_pose", "human_state"],
            lambda: _play(url, log_path, PERCEPTION_INPUTS),
            120.0,
        )
    finally:
        node.terminate()
        node.wait(10)
    original = MissionLog.load(log_path, channels=["sim_ground_truth", "robot_pose"])
    gt = original.series("sim_ground_truth", "robot_x", "robot_y", "person_x", "person_y")
    poses = [
        p
        for p in got["robot_pose"]
        if p.status == local_plan_lcmt.OK and gt["t"][0] <= p.utime * 1e-6 <= gt["t"][-1]
    ]
    assert len(poses) > 50
    t = np.array([p.utime for p in poses]) * 1e-6
    err = np.hypot(
        np.array([p.x for p in poses]) - np.interp(t, gt["t"], gt["robot_x"]),
        np.array([p.y for p in poses]) - np.interp(t, gt["t"], gt["robot_y"]),
    )
    assert np.sqrt(np.mean(err**2)) < 0.05
    orig = original.series("robot_pose", "x", "y")
    k = np.clip(np.searchsorted(orig["t"], t), 0, len(orig["t"]) - 1)
    same = np.abs(orig["t"][k] - t) < 1e-3  # the same scan, matched by its stamp
    assert same.mean() > 0.5
    diff = np.hypot(
        np.array([p.x for p in poses])[same] - orig["x"][k][same],
        np.array([p.y for p in poses])[same] - orig["y"][k][same],
    )
    assert np.percentile(diff, 90) < 0.03
    people = [h for h in got["human_state"] if h.valid]
    assert len(people) > 20
    th = np.array([h.utime for h in people]) * 1e-6
    hx = np.array([h.x for h in people]) - np.interp(th, gt["t"], gt["person_x"])
    hy = np.array([h.y for h in people]) - np.interp(th, gt["t"], gt["person_y"])
    perr = np.hypot(hx, hy)
    assert np.sqrt(np.mean(perr**2)) < 0.2


def _write_planning_inputs(path: Path, scenario: Scenario) -> None:
    """A log with no sim in it: the map, the goal and a still pair at the start, 3 s at 50 Hz."""
    from domain.occupancy_map import OccupancyGrid
    from evaluation.mission import goal_message
    from lcmtypes.hybrid_state_lcmt import hybrid_state_lcmt

    t0 = 1_000_000_000
    log = lcm.EventLog(str(path), "w", overwrite=True)
    grid_msg = OccupancyGrid.load(scenario.map_path).to_lcm(t0)
    q = scenario.initial_q()
    for k in range(150):
        utime = t0 + k * 20_000
        if k % 25 == 0:
            log.write_event(utime, "map", grid_msg.encode())
            goal = goal_message(scenario.goal, 1, utime)
            log.write_event(utime, "guide_goal", goal.encode())
        hs = hybrid_state_lcmt()
        hs.utime = utime
        hs.x, hs.y, hs.theta, hs.phi, hs.l = (float(v) for v in q)
        hs.mode, hs.tension, hs.valid = TAUT, 20.0, True
        log.write_event(utime, "hybrid_state", hs.encode())
    log.close()


def test_replay_into_a_fresh_planning_process_needs_no_sim(tmp_path):
    scenario = Scenario.load(SCENARIOS / "open_room")
    log_path = tmp_path / "inputs.lcmlog"
    _write_planning_inputs(log_path, scenario)
    url = private_lcm_url(3)
    node = _replay_process("apps.planning", scenario.path, url)
    time.sleep(3.0)
    try:
        got = _collect(
            url,
            ["local_plan", "global_path"],
            lambda: _play(url, log_path),
            30.0,
        )
    finally:
        node.terminate()
        node.wait(10)
    plans = [p for p in got["local_plan"] if p.status == local_plan_lcmt.OK]
    assert len(plans) >= 15  # 10 Hz over most of the 3 s
    q0 = scenario.initial_q()
    for p in plans:
        assert abs(p.x[0] - q0[0]) < 1e-3 and abs(p.y[0] - q0[1]) < 1e-3  # starts at the state
        assert p.x[-1] > p.x[0] + 0.3  # heads for the goal, which lies straight ahead in +x
        assert max(abs(v) for v in p.vx) <= scenario.model.max_speed + 1e-6
    path = [g for g in got["global_path"] if g.status == global_path_lcmt.OK]
    assert path and path[-1].num_points > 2


@pytest.fixture(scope="module")
def doorway_metrics(tmp_path_factory) -> tuple[dict, str]:
    """`paper_doorway` seed 0 as a user runs it: `python -m apps.run_lockstep`, in a process of
    its own (missions run one after another in one process were seen to degrade; see the
    README's open issues). (metrics.json, the end of its output)."""
    runs = tmp_path_factory.mktemp("doorway")
    proc = subprocess.run(
        [sys.executable, "-m", "apps.run_lockstep", "--scenario", str(SCENARIOS / "paper_doorway"),
         "--seed", "0", "--runs-dir", str(runs)],
        cwd=ROOT, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout[-1500:] + proc.stderr[-1500:]
    run_dir = Path(proc.stdout.strip().splitlines()[-1])
    return json.loads((run_dir / "metrics.json").read_text()), proc.stdout[-1500:]


def test_lockstep_mission_through_the_paper_doorway(doorway_metrics):
    m, out = doorway_metrics
    assert m["outcome"] == Outcome.SUCCESS, out
    assert m["robot_collisions"] == 0 and m["person_collisions"] == 0


def test_the_paper_doorway_mission_has_a_slack_phase_at_the_side_door(doorway_metrics):
    m, _ = doorway_metrics
    assert len(m["slack_episodes"]) >= 1
    # one slack phase happens at the narrow second doorway (x in 13.8..14.8)
    at_door = [e for e in m["slack_episodes"] if 12.5 <= e["robot_xy"][0] <= 16.0]
    assert at_door
    # ... and the person comes to rest in it, the paper's criterion (< 0.05 m/s)
    assert min(e["person_speed_min"] for e in at_door) < STILL_SPEED

"""The process table, the lcm-spy jar, and metrics/plots computed from a hand-made log."""

from __future__ import annotations

import io
import math
import subprocess
import zipfile

import lcm
import numpy as np
import pytest

from apps.processes import PROCESSES, LaunchOptions
from domain.model import SLACK, TAUT, ModelParams
from domain.occupancy_map import OccupancyGrid
from evaluation.mission_log import MissionLog
from evaluation.run_folder import write_report
from lcmtypes.guide_goal_lcmt import guide_goal_lcmt
from lcmtypes.sim_ground_truth_lcmt import sim_ground_truth_lcmt
from runtime.cli import ProgressLine
from runtime.services import SERVICES
from tests.conftest import ROOT


def test_process_names_are_unique_and_the_sim_is_optional():
    names = [p.name for p in PROCESSES]
    assert len(names) == len(set(names))
    sim = next(p for p in PROCESSES if p.name == "sim")
    opts = LaunchOptions("s.yaml", 3, "udpm://239.255.76.67:7667?ttl=0", "run.lcmlog")
    assert sim.should_run(opts)
    assert not sim.should_run(LaunchOptions(**{**vars(opts), "real_robot": True}))
    argv = next(p for p in PROCESSES if p.name == "control").argv(opts)
    assert argv[-6:] == ["--scenario", "s.yaml", "--seed", "3", "--lcm-url", opts.lcm_url]


def test_logger_records_exactly_the_logged_channels():
    logger = next(p for p in PROCESSES if p.name == "logger")
    argv = logger.argv(LaunchOptions("s", 0, "udpm://239.255.76.67:7667?ttl=0", "x.lcmlog"))
    regex = argv[argv.index("-c") + 1]
    for channel, svc in SERVICES.items():
        assert (f"|{channel}|" in f"|{regex[2:-2]}|") == svc.logged


def test_spy_jar_holds_every_type():
    jar = ROOT / "build" / "guide_dog_types.jar"
    names = set(zipfile.ZipFile(jar).namelist())
    for svc in SERVICES.values():
        assert f"lcmtypes/{svc.msg_type.__name__}.class" in names


def test_spy_target_points_lcm_spy_at_the_jar():
    out = subprocess.run(["make", "-n", "spy"], cwd=ROOT, capture_output=True, text=True).stdout
    assert "CLASSPATH=build/guide_dog_types.jar" in out and "lcm-spy" in out


def _write_fake_run(path, grid: OccupancyGrid) -> None:
    """20 s: the pair walks along x at 0.5 m/s, the leash slack for t in [8, 10) s."""
    log = lcm.EventLog(str(path), "w", overwrite=True)
    goal = guide_goal_lcmt()
    goal.x, goal.y, goal.tolerance, goal.valid = 8.0, 2.0, 0.5, True
    log.write_event(0, "guide_goal", goal.encode())
    log.write_event(0, "map", grid.to_lcm(0).encode())
    for k in range(0, 1001):
        t = k * 0.02
        gt = sim_ground_truth_lcmt()
        gt.utime = round(t * 1e6)
        slack = 8.0 <= t < 10.0
        gt.robot_x, gt.robot_y = 2.2 + 0.5 * t, 2.0
        gt.person_x = 1.0 + 0.5 * min(t, 8.0) + 0.5 * max(t - 10.0, 0.0)
        gt.person_y = 2.0
        gt.person_vx = 0.0 if slack else 0.5
        gt.mode = SLACK if slack else TAUT
        gt.tension = 2.0 if slack else 70.0
        log.write_event(gt.utime, "sim_ground_truth", gt.encode())
    log.close()


def test_metrics_and_plots_from_a_log(tmp_path):
    occ = np.zeros((80, 200), dtype=bool)
    occ[:10, :] = True  # wall below y = 0.5
    grid = OccupancyGrid(occ, 0.05)
    _write_fake_run(tmp_path / "run.lcmlog", grid)
    m = write_report(tmp_path / "run.lcmlog", tmp_path, ModelParams())
    # person reaches x = 7.5 (0.5 m from the goal) at 1 + 0.5 * 8 + 0.5 * (t - 10) = 7.5 -> t = 15
    assert m["time_to_goal_s"] == pytest.approx(15.0, abs=0.03)
    assert m["success"] is True
    (ep,) = m["slack_episodes"]
    assert ep["start_s"] == pytest.approx(8.0, abs=0.03)
    assert ep["duration_s"] == pytest.approx(2.0, abs=0.05)
    assert ep["person_speed_max"] == 0.0
    assert ep["person_still_s"] == pytest.approx(2.0, abs=0.05)
    # robot at y = 2.0: 1.5 m above the wall face at y = 0.5, less its radius
    assert m["min_clearance_m"]["robot"] == pytest.approx(1.5 - 0.2, abs=0.03)
    assert m["min_clearance_m"]["leash"] == pytest.approx(1.5, abs=0.03)
    for png in m["plots"]:
        assert (tmp_path / png.split("/")[-1]).stat().st_size > 10_000
    assert MissionLog.load(tmp_path / "run.lcmlog").undecodable == 0
    assert not math.isnan(m["final_person_to_goal_m"])


def test_readme_channel_table_is_the_service_table():
    from runtime.services import markdown_table

    readme = (ROOT / "README.md").read_text()
    start = readme.index("<!-- channel-table -->") + len("<!-- channel-table -->\n")
    end = readme.index("<!-- /channel-table -->")
    assert readme[start:end].strip() == markdown_table().strip()


def test_ci_runs_the_readme_test_command():
    assert "make test" in (ROOT / "README.md").read_text()
    ci = (ROOT / ".ci" / "run").read_text().strip().splitlines()
    assert ci[-1] == "make test"


def test_receive_buffer_is_added_once():
    from runtime.lcm_tools import with_receive_buffer

    url = with_receive_buffer("udpm://239.255.76.67:7667?ttl=0")
    assert url.startswith("udpm://239.255.76.67:7667?ttl=0&recv_buf_size=")
    assert with_receive_buffer(url) == url
    assert with_receive_buffer("udpm://239.255.76.67:7667").endswith("7667?recv_buf_size=4194304")


def test_progress_of_slow_work_shows_a_rate_per_minute_and_ends_its_line():
    out = io.StringIO()
    progress = ProgressLine("bench", "queries", stream=out)
    progress(0, 4)
    assert "starting" in out.getvalue()  # no time left guessed from nothing done
    progress.start -= 30.0  # one query done in 30 s
    progress.last = 0.0
    progress(1, 4, "paper_doorway")
    assert "2.0 queries/min" in out.getvalue() and "paper_doorway" in out.getvalue()
    progress(4, 4)
    assert out.getvalue().endswith("\n") and "4/4 queries (100.0 %)" in out.getvalue()

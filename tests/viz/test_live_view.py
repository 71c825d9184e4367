"""The live view in a real browser: headless Chromium loads the page while a short lockstep
mission runs (its messages forwarded to LCM, where the separate view process listens), and a
screenshot shows the map and, where the robot is at the end, pixels of the robot's colour.

Needs the `viewer` extra (rerun-sdk) and Debian's Chromium (`apt-get install -y chromium`);
without either the test is skipped and says which is missing."""

from __future__ import annotations

import time

import cv2
import numpy as np
import pytest

from apps.stack import build_nodes
from apps.view import forward_lockstep, start_view_process, stop_view_process, viewer_available
from domain.model import ModelParams
from domain.occupancy_map import OccupancyGrid
from domain.scenario import Scenario
from evaluation.mission import MissionNode
from lcmtypes.hybrid_state_lcmt import hybrid_state_lcmt
from runtime.lockstep import LockstepRuntime
from tests.conftest import SCENARIOS, private_lcm_url
from tests.viz.conftest import SHORT_RUN_S
from viz import scene
from viz.headless_browser import Chromium, chromium_path

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(
        not viewer_available(),
        reason="the `viewer` extra (rerun-sdk) is not installed: pip install -e '.[viewer]'",
    ),
    pytest.mark.skipif(
        chromium_path() is None,
        reason="no Chromium for the browser test: apt-get install -y chromium (README)",
    ),
]

SCENARIO = SCENARIOS / "open_room" / "scenario.yaml"
MOVED_M = 0.5  # the run lasts until the robot is this far from its start [m]
MAX_RUN_S = 30.0  # simulated
SETTLE_TIMEOUT_S = 120.0  # for the page to show the end of the run, on a loaded machine
COLOUR_TOLERANCE = 40  # per channel, for anti-aliasing and blending


def _near(img: np.ndarray, rgb: tuple[int, int, int], tol: int) -> np.ndarray:
    return (np.abs(img.astype(int) - np.array(rgb)) <= tol).all(axis=2)


def locate_robot(png, extent) -> tuple[tuple[int, int, int, int] | None, tuple | None, int]:
    """(map box in pixels, robot centroid in map metres, robot pixel count) on a screenshot."""
    img = cv2.cvtColor(cv2.imread(str(png)), cv2.COLOR_BGR2RGB)
    on_map = (_near(img, scene.MAP_FREE, 10) | _near(img, scene.MAP_OCCUPIED, 10)).astype(np.uint8)
    count, _, stats, _ = cv2.connectedComponentsWithStats(on_map, connectivity=8)
    if count < 2:
        return None, None, 0
    largest = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))  # label 0 is the background
    c0, r0, w, h = (int(v) for v in stats[largest, :4])
    if w < 50 or h < 50:
        return None, None, 0
    c1, r1 = c0 + w, r0 + h
    robot = _near(img[r0:r1, c0:c1], scene.ROBOT, COLOUR_TOLERANCE)
    if robot.sum() == 0:
        return (c0, c1, r0, r1), None, 0
    rr, cc = np.nonzero(robot)
    x0, x1, y0, y1 = extent
    x = x0 + (cc.mean() + 0.5) / (c1 - c0) * (x1 - x0)
    y = y1 - (rr.mean() + 0.5) / (r1 - r0) * (y1 - y0)
    return (c0, c1, r0, r1), (x, y), int(robot.sum())


def test_the_page_shows_the_map_and_the_robot_during_a_lockstep_run(tmp_path):
    scenario = Scenario.load(SCENARIO)
    grid = OccupancyGrid.load(scenario.map_path)
    lcm_url = private_lcm_url(2)
    view, url = start_view_process(lcm_url, SCENARIO, tmp_path / "view.log")
    try:
        with Chromium(tmp_path / "profile") as browser:
            browser.open(url)  # the page loads while the mission runs
            mission = MissionNode(scenario, peers=("sim", "perception", "planning", "control"))
            rt = LockstepRuntime([*build_nodes(scenario, scenario.seed), mission])
            last: dict[str, hybrid_state_lcmt] = {}
            rt.listen("hybrid_state", lambda _, d: last.update(q=hybrid_state_lcmt.decode(d)))
            forward_lockstep(rt, lcm_url)
            start = scenario.start

            def moved() -> bool:
                q = last.get("q")
                return q is not None and np.hypot(q.x - start.x, q.y - start.y) >= MOVED_M

            rt.run_for(SHORT_RUN_S)
            while not moved() and rt.now_utime() < MAX_RUN_S * 1e6:
                rt.run_for(1.0)
            rt.stop()
            final = last["q"]
            # the stack's part: only a robot that moved shows the page follows the run
            assert moved(), f"the robot did not move in {MAX_RUN_S} s (stack, not view)"
            deadline = time.monotonic() + SETTLE_TIMEOUT_S
            while True:
                shot = browser.screenshot(tmp_path / "view.png")
                box, robot, n = locate_robot(shot, grid.extent)
                if robot is not None and np.hypot(robot[0] - final.x, robot[1] - final.y) < 0.15:
                    break
                if time.monotonic() > deadline:
                    break
                time.sleep(2.0)
    finally:
        stop_view_process(view)
    print(f"screenshot: {shot}")
    assert box is not None, f"no map on the page ({shot})"
    c0, c1, r0, r1 = box
    x0, x1, y0, y1 = grid.extent
    assert abs((c1 - c0) / (r1 - r0) - (x1 - x0) / (y1 - y0)) < 0.05  # the map, undistorted
    assert robot is not None, f"no pixel of the robot's colour on the map ({shot})"
    px_per_m = (c1 - c0) / (x1 - x0)
    disc_px = np.pi * (ModelParams().robot_radius * px_per_m) ** 2
    assert n > 0.3 * disc_px  # a footprint, not a stray pixel
    err = np.hypot(robot[0] - final.x, robot[1] - final.y)
    assert err < 0.15, f"robot drawn at {robot}, last pose ({final.x:.2f}, {final.y:.2f})"

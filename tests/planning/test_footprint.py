"""planning.footprint's look-ups against exact geometry: on a map of 0.1 m cells (real buildings
are built at that) the field is looked up on 0.05 m cells, its error stays within the pad, and a
passage the coarse look-up refused is planned with the clearances kept; and the person's walk
(planning.person_reach) on the same field, with the point it reaches a given distance on."""

from __future__ import annotations

import math

import numpy as np
import pytest

import planning.footprint as footprint
from domain.model import Q, person_position
from domain.occupancy_map import OccupancyGrid
from domain.scenario import Scenario
from planning.footprint import Footprint, lookup_subdivision, person_field
from planning.global_planner import (
    STATUS_NO_PASSAGE,
    STATUS_OK,
    GlobalPlannerConfig,
    PersonGoal,
    plan_global,
)
from planning.person_reach import PersonReach
from tests.conftest import SCENARIOS

CONFIG = GlobalPlannerConfig(planner="lattice")
MODEL = Scenario.load(SCENARIOS / "open_room").model


def diagonal_corridor(width: float, res: float = 0.1, n: int = 100) -> OccupancyGrid:
    """A corridor along y = x, its cells free where their centres lie within width/2 of the
    line: the staircase walls a 45 deg corridor of a real building has at `res`."""
    ys, xs = (np.mgrid[0:n, 0:n] + 0.5) * res
    along = (xs + ys) / math.sqrt(2)
    free = (np.abs(ys - xs) / math.sqrt(2) < width / 2) & (along > 1.0)
    free &= along < n * res * math.sqrt(2) - 1.0
    return OccupancyGrid(~free, res, (0.0, 0.0), name="diagonal_corridor")


def exact_clearance(grid: OccupancyGrid, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Euclidean distance [m] from each point to the nearest blocked cell's square."""
    rows, cols = np.nonzero(grid.occupied | grid.unknown)
    cx, cy = grid.cell_center(rows, cols)
    half = 0.5 * grid.resolution
    dx = np.maximum(np.abs(np.asarray(x)[:, None] - cx[None, :]) - half, 0.0)
    dy = np.maximum(np.abs(np.asarray(y)[:, None] - cy[None, :]) - half, 0.0)
    return np.hypot(dx, dy).min(axis=1)


def test_cells_of_0_1_m_are_split_in_two_and_float32_resolutions_are_not_split_further():
    occ = np.zeros((4, 4), dtype=bool)
    for res, k in ((0.1, 2), (float(np.float32(0.1)), 2), (float(np.float32(0.05)), 1), (0.2, 4)):
        assert lookup_subdivision(OccupancyGrid(occ, res)) == k
    fp = Footprint(diagonal_corridor(0.8), MODEL, CONFIG.margin, CONFIG.leash_clearance)
    assert fp.pad == pytest.approx(0.05 * math.sqrt(0.5) + 0.025)  # was 0.096 on 0.1 m cells


def test_a_look_up_less_its_pad_never_exceeds_the_exact_clearance():
    grid = diagonal_corridor(0.8)
    fp = Footprint(grid, MODEL, CONFIG.margin, CONFIG.leash_clearance)
    rng = np.random.default_rng(0)
    x, y = rng.uniform(0.0, 10.0, 3000), rng.uniform(0.0, 10.0, 3000)
    looked_up = np.array([fp.distance(a, b) for a, b in zip(x, y, strict=True)])
    exact = exact_clearance(grid, x, y)
    lookup_pad = fp.pad - 0.5 * fp.step  # the pad's share for a point look-up
    # The field is a cell centre's distance to the nearest blocked centre less half a cell: for
    # a diagonal neighbour that is (sqrt 2 - 1) / 2 of a cell more than to its square's corner.
    field_excess = (math.sqrt(2.0) - 1.0) / 2.0 * 0.05
    assert np.all(looked_up - lookup_pad <= exact + field_excess + 1e-9)
    assert np.max(exact - looked_up) < 0.1  # and it is a distance, not a bound far below one


def test_a_diagonal_corridor_the_coarse_look_up_refused_is_planned_with_clearance(monkeypatch):
    # 0.8 m between staircase walls on 0.1 m cells: looked up on its own cells (pad 0.096 m) the
    # corridor had no place for the person; on 0.05 m cells it has, by the exact geometry.
    grid = diagonal_corridor(0.8)
    c = math.sqrt(0.5)
    q0 = np.array([2.2 + 1.2 * c, 2.2 + 1.2 * c, math.pi / 4, 0.0, 1.2])
    goal = PersonGoal(7.5, 7.5, 0.5, math.pi / 4)
    path = plan_global(grid, q0, goal, MODEL, CONFIG)
    assert path.status == STATUS_OK, path.reason
    w = path.waypoints
    hx, hy = person_position(Q(*w.T))
    need = MODEL.person_radius + CONFIG.margin
    assert exact_clearance(grid, np.asarray(hx), np.asarray(hy)).min() >= need
    assert exact_clearance(grid, w[:, 0], w[:, 1]).min() >= MODEL.robot_radius + CONFIG.margin
    monkeypatch.setattr(footprint, "LOOKUP_CELL", 0.1)
    assert plan_global(grid, q0, goal, MODEL, CONFIG).status == STATUS_NO_PASSAGE


def test_the_persons_walk_is_planned_on_the_field_the_footprint_reads():
    # A person the Footprint finds clear must have a walk to the goal. Planned on the coarse
    # field, a replanning pair beside a place marked blocked was told "no passage wide enough
    # for the person" mid-mission (held-out mit_route_00, offset person): its start had passed.
    grid = diagonal_corridor(1.4)
    avoid = [(5.3, 4.7, 0.3)]  # a blocked place beside the corridor's middle line
    fp = Footprint(grid, MODEL, CONFIG.margin, CONFIG.leash_clearance, avoid)
    reach = PersonReach(grid, fp.person_grid, fp.person_threshold, (7.5, 7.5), 0.1)
    coarse = PersonReach(grid, person_field(grid, avoid), fp.person_threshold, (7.5, 7.5), 0.1)
    clear = [
        (x, x + d)
        for x in np.arange(3.0, 7.0, 0.013)
        for d in np.arange(-0.6, 0.6, 0.011)
        if fp.person_slack(x, x + d) >= 0.0
    ]
    assert clear and all(reach.distance(x, y) < math.inf for x, y in clear)
    assert any(coarse.distance(x, y) == math.inf for x, y in clear)  # what it was


def test_the_point_ahead_on_the_persons_walk_follows_the_corridor():
    # An L: along y = 1 to x = 6, then up x = 6 to the goal at (6, 6), 0.8 m wide.
    occ = np.ones((80, 80), dtype=bool)
    occ[6:14, 2:64] = False  # y 0.6..1.4, x 0.2..6.4
    occ[6:70, 56:64] = False  # x 5.6..6.4, y 0.6..7.0
    grid = OccupancyGrid(occ, 0.1, (0.0, 0.0), name="L")
    fp = Footprint(grid, MODEL, CONFIG.margin, CONFIG.leash_clearance)
    reach = PersonReach(grid, fp.person_grid, fp.person_threshold, (6.0, 6.0), 0.1)
    x, y = reach.ahead(1.0, 1.0, 3.0)  # 3 m on along the corridor
    assert x == pytest.approx(4.0, abs=0.15) and y == pytest.approx(1.0, abs=0.15)
    assert reach.distance(1.0, 1.0) - reach.distance(x, y) == pytest.approx(3.0, abs=0.1)
    x, y = reach.ahead(5.0, 1.0, 3.0)  # round the corner: 0.9 m to it, then 2.1 m up
    assert x == pytest.approx(6.0, abs=0.2) and y == pytest.approx(3.2, abs=0.25)
    assert reach.ahead(1.0, 1.0, 50.0) == pytest.approx((6.05, 6.05))  # no farther than the goal
    assert reach.ahead(3.0, 5.0, 1.0) is None  # in a wall: no walk

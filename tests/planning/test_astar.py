"""The paper's A* baseline: the taut tractrix it plans with matches domain.model, it finds the
paper map's path from the start room to the corridor's end, and (being taut-only and on a
0.5 m lattice) it cannot pass the 1.0 m side doorway."""

from __future__ import annotations

import math

import numpy as np
import pytest

from domain.model import TAUT, Q, U, person_position, rates
from domain.occupancy_map import OccupancyGrid
from domain.scenario import Scenario
from planning.astar_baseline import STEP_X, STEP_Y, astar_baseline, tractrix_psi
from planning.global_planner import (
    STATUS_OK,
    STATUS_UNREACHABLE,
    GlobalPlannerConfig,
    PersonGoal,
    robot_goal,
)
from tests.conftest import SCENARIOS
from tests.planning.pair_checks import min_clearances, replay_person_error

CONFIG = GlobalPlannerConfig(max_expansions=10**6)  # the lattice's whole reach


def test_tractrix_matches_the_taut_model():
    p = Scenario.load(SCENARIOS / "open_room").model
    # Robot yaw 0.9 rad, leash along it; the robot walks 1.5 m along world x (yaw held).
    q = np.array([0.0, 0.0, 0.9, 0.0, p.leash_length])
    c, s = math.cos(q[2]), math.sin(q[2])
    vx_world = 1.0 / p.alpha[0]  # the taut model discounts the command by alpha_x
    u = np.array([c * vx_world, -s * vx_world, 0.0])
    dt = 1e-3
    for _ in range(1500):
        q = q + dt * np.array(rates(Q(*q), U(*u), TAUT, p), dtype=float)
    psi = tractrix_psi(0.9, 0.0, 1.5, p.leash_length)
    assert abs(q[0] - 1.5) < 1e-9
    assert abs((q[2] - q[3]) - psi) < 1e-3
    xh = np.array(person_position(Q(*q)), dtype=float)
    np.testing.assert_allclose(xh, [1.5 - 1.2 * math.cos(psi), -1.2 * math.sin(psi)], atol=1e-3)


def load() -> tuple[Scenario, OccupancyGrid]:
    scenario = Scenario.load(SCENARIOS / "paper_doorway")
    return scenario, OccupancyGrid.load(scenario.map_path)


def test_astar_finds_the_paper_map_path_to_the_corridor_end():
    scenario, grid = load()
    m = scenario.model
    q0 = scenario.initial_q()
    goal = robot_goal(12.5, 4.7, 0.0, m)  # through the 1.5 m doorway to the corridor's end
    path = astar_baseline(grid, q0, PersonGoal(12.5, 4.7, 0.5, 0.0), m, CONFIG)
    assert path.status == STATUS_OK, path.reason
    end = path.waypoints[-1]
    assert abs(end[0] - goal[0]) <= 0.5 * STEP_X and abs(end[1] - goal[1]) <= 0.5 * STEP_Y
    assert np.all(path.modes == TAUT)
    np.testing.assert_allclose(path.waypoints[:, 4], m.leash_length)
    robot, person, leash = min_clearances(grid, path.waypoints)
    assert robot >= m.robot_radius + CONFIG.margin
    assert person >= m.person_radius + CONFIG.margin
    assert leash >= CONFIG.leash_clearance
    assert replay_person_error(path.waypoints, path.modes, m) < 0.01
    assert path.length >= goal[0] - q0[0] - STEP_X
    assert path.cost == path.time_estimate_s == pytest.approx(path.times[-1])
    assert path.cost > 0.0


def test_astar_cannot_pass_the_side_doorway():
    scenario, grid = load()
    m = scenario.model
    g = scenario.goal
    goal = PersonGoal(g.x, g.y, g.tolerance, g.theta)
    path = astar_baseline(grid, scenario.initial_q(), goal, m, CONFIG)
    assert path.status == STATUS_UNREACHABLE
    assert "exhausted" in path.reason

"""The OMPL global planner: valid, model-consistent paths on the bundled maps, and a clear
status for a goal in a wall, an invalid start and an unreachable goal."""

from __future__ import annotations

import math

import numpy as np
import pytest

from core.config import ConfigError, from_dict
from core.model import SLACK, TAUT
from core.occupancy_map import OccupancyGrid
from core.scenario import Scenario
from planning.global_planner import (
    STATUS_GOAL_IN_COLLISION,
    STATUS_OK,
    STATUS_START_INVALID,
    STATUS_UNREACHABLE,
    GlobalPlannerConfig,
    plan_global,
    robot_goal,
)
from tests.conftest import SCENARIOS
from tests.planning.pair_checks import min_clearances, persons, replay_person_error

CONFIG = GlobalPlannerConfig(time_limit=5.0)  # generous: tests must not depend on speed


def load(name: str) -> tuple[Scenario, OccupancyGrid]:
    scenario = Scenario.load(SCENARIOS / name)
    return scenario, OccupancyGrid.load(scenario.map_path)


def mission(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    g = scenario.goal
    return scenario.initial_q(), robot_goal(g.x, g.y, g.theta, scenario.model)


def test_robot_goal_is_l0_ahead_of_the_person_goal():
    scenario, _ = load("open_room")
    q = robot_goal(7.5, 4.0, math.pi / 2, scenario.model)
    np.testing.assert_allclose(q, [7.5, 5.2, math.pi / 2, 0.0, 1.2], atol=1e-12)
    np.testing.assert_allclose(persons(q[None])[0], [7.5, 4.0], atol=1e-12)


@pytest.mark.parametrize("name", ["open_room", "straight_corridor"])
def test_path_is_clear_consistent_and_ends_at_the_goal(name):
    scenario, grid = load(name)
    q0, goal = mission(scenario)
    path = plan_global(grid, q0, goal, scenario.model, CONFIG)
    assert path.status == STATUS_OK, path.reason
    w = path.waypoints
    assert w.shape[1] == 5 and len(w) == len(path.modes) >= 2
    np.testing.assert_allclose(w[0], q0)
    np.testing.assert_allclose(w[-1], goal)
    m = scenario.model
    robot, person, leash = min_clearances(grid, w)
    assert robot >= m.robot_radius + CONFIG.margin
    assert person >= m.person_radius + CONFIG.margin
    assert leash >= CONFIG.leash_clearance
    assert np.all(w[:, 4] <= m.leash_length + 1e-9) and np.all(w[:, 4] >= m.min_leash - 1e-9)
    steps = np.hypot(*np.diff(w[:, :2], axis=0).T)
    assert steps.max() <= CONFIG.waypoint_spacing + 1e-9
    assert path.length == pytest.approx(steps.sum(), rel=1e-6)
    # A straight-line guide in open space: no detour beyond a few percent.
    assert path.length <= 1.05 * np.hypot(*(goal[:2] - q0[:2]))
    assert set(np.unique(path.modes)) <= {SLACK, TAUT}
    assert replay_person_error(w, path.modes, m) < 0.01


def test_slack_start_is_planned_from_where_the_person_stands():
    scenario, grid = load("open_room")
    q0, goal = mission(scenario)
    q0 = q0.copy()
    q0[4] = 0.8  # the person stands 0.8 m behind the robot
    path = plan_global(grid, q0, goal, scenario.model, CONFIG)
    assert path.status == STATUS_OK, path.reason
    assert path.modes[0] == SLACK
    np.testing.assert_allclose(persons(path.waypoints[:2]), persons(q0[None]).repeat(2, 0))
    assert replay_person_error(path.waypoints, path.modes, scenario.model) < 0.01


def test_goal_in_a_wall_is_reported():
    scenario, grid = load("paper_doorway")
    q0, _ = mission(scenario)
    goal = robot_goal(10.0, 3.0, 0.0, scenario.model)  # person inside the corridor's wall
    path = plan_global(grid, q0, goal, scenario.model, CONFIG)
    assert path.status == STATUS_GOAL_IN_COLLISION
    assert "goal in collision" in path.reason and "person" in path.reason
    assert len(path.waypoints) == 0


@pytest.mark.parametrize(
    "bad", [np.array([0.1, 0.1, 0.0, 0.0, 1.2]), np.array([4.0, np.nan, 0.0, 0.0, 1.2])]
)
def test_invalid_start_is_reported(bad):
    scenario, grid = load("paper_doorway")
    _, goal = mission(scenario)
    path = plan_global(grid, bad, goal, scenario.model, CONFIG)
    assert path.status == STATUS_START_INVALID
    assert path.reason.startswith("start")


def two_rooms(gap: float) -> OccupancyGrid:
    """Two 4 m x 4 m rooms joined by a doorway `gap` wide (0 for none)."""
    res = 0.05
    occ = np.ones((100, 180), dtype=bool)
    occ[10:90, 10:90] = False
    occ[10:90, 90 + 4 : 170 + 4] = False
    if gap > 0:
        half = round(gap / res / 2)
        occ[50 - half : 50 + half, 90 : 90 + 4] = False
    return OccupancyGrid(occ, res, (0.0, 0.0), name="two_rooms")


def test_goal_behind_a_wall_is_unreachable_at_once():
    scenario, _ = load("open_room")
    m = scenario.model
    grid = two_rooms(0.0)
    q0 = np.array([3.0, 2.5, 0.0, 0.0, 1.2])
    path = plan_global(grid, q0, robot_goal(6.5, 2.5, 0.0, m), m, CONFIG)
    assert path.status == STATUS_UNREACHABLE
    assert "no passage wide enough for the person" in path.reason


def test_swapped_order_in_a_dead_end_is_unreachable_within_the_limit():
    # A 0.7 m tunnel off a room: robot and person each fit, but not side by side, so the
    # robot (which leads) can never end up between the person and the way out.
    scenario, _ = load("open_room")
    m = scenario.model
    occ = np.ones((100, 200), dtype=bool)
    occ[10:90, 10:90] = False  # room, x 0.5..4.5
    occ[43:57, 90:180] = False  # tunnel y 2.15..2.85, x 4.5..9.0
    grid = OccupancyGrid(occ, 0.05, (0.0, 0.0), name="dead_end")
    q0 = np.array([3.0, 2.5, 0.0, 0.0, 1.2])
    goal = robot_goal(8.5, 2.5, math.pi, m)  # person deep inside, robot toward the room
    path = plan_global(grid, q0, goal, m, GlobalPlannerConfig(time_limit=1.0))
    assert path.status == STATUS_UNREACHABLE
    assert path.reason.startswith("no path found within 1.00 s")
    reachable = plan_global(grid, q0, robot_goal(7.3, 2.5, 0.0, m), m, CONFIG)
    assert reachable.status == STATUS_OK, reachable.reason


def test_config_loads_from_a_mapping_and_rejects_bad_values():
    cfg = from_dict(GlobalPlannerConfig, {"planner": "bitstar", "taut_only": True}, "planning")
    assert cfg.planner == "bitstar" and cfg.taut_only
    with pytest.raises(ConfigError, match="planner"):
        from_dict(GlobalPlannerConfig, {"planner": "dijkstra"}, "planning")
    with pytest.raises(ConfigError):
        from_dict(GlobalPlannerConfig, {"max_pull_angle": 2.0}, "planning")


def test_start_inside_the_margin_is_planned_out_with_the_margin_left():
    scenario, grid = load("straight_corridor")  # free y in [1.0, 3.0]
    q0, goal = mission(scenario)
    m = scenario.model
    q0 = q0.copy()
    # Robot and person (behind it, same y) 0.09 m beyond their footprints from the lower wall:
    # inside the 0.05 m margin plus the 0.05 m discretisation pad, outside the footprints.
    q0[1] = 1.0 + m.robot_radius + 0.09
    path = plan_global(grid, q0, goal, m, CONFIG)
    assert path.status == STATUS_OK, path.reason
    assert "inside the clearance margin" in path.reason
    robot, person, _ = min_clearances(grid, path.waypoints)
    assert min(robot, person) >= m.robot_radius
    q0[1] = 1.0 + m.robot_radius - 0.02  # the footprints themselves reach into the wall
    assert plan_global(grid, q0, goal, m, CONFIG).status == STATUS_START_INVALID

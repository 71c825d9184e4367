"""The paper's point (architecture §1 and §4): on `paper_doorway` the hybrid planner passes
the 1.0 m side doorway at the corridor's end with a slack phase, and a taut-only (rigid) guide
cannot, because the pulled person cuts the corner into the jamb."""

from __future__ import annotations

import numpy as np

from domain.model import SLACK
from domain.occupancy_map import OccupancyGrid
from domain.scenario import Scenario
from planning.global_planner import (
    STATUS_OK,
    STATUS_UNREACHABLE,
    GlobalPlannerConfig,
    PersonGoal,
    plan_global,
    robot_goal,
)
from tests.conftest import SCENARIOS
from tests.planning.pair_checks import min_clearances, persons, replay_person_error

DOOR_X = (13.8, 14.8)  # the side doorway in the corridor's upper wall [m]
DOOR_Y = (5.6, 5.8)
CORRIDOR_Y = (3.8, 5.6)


def load():
    scenario = Scenario.load(SCENARIOS / "paper_doorway")
    g = scenario.goal
    goal = PersonGoal(g.x, g.y, g.tolerance, g.theta)
    return scenario, OccupancyGrid.load(scenario.map_path), scenario.initial_q(), goal


def test_hybrid_plan_passes_the_side_doorway_with_a_slack_phase():
    scenario, grid, q0, goal = load()
    m = scenario.model
    config = GlobalPlannerConfig(planner="lattice")
    path = plan_global(grid, q0, goal, m, config)
    assert path.status == STATUS_OK, path.reason
    w, modes = path.waypoints, path.modes
    np.testing.assert_allclose(w[-1], robot_goal(goal.x, goal.y, goal.theta, m))
    robot, person, leash = min_clearances(grid, w)
    assert robot >= m.robot_radius + config.margin
    assert person >= m.person_radius + config.margin
    assert leash >= config.leash_clearance
    assert replay_person_error(w, modes, m) < 0.01
    h = persons(w)
    # The person walks up through the doorway...
    in_door = (h[:, 0] > DOOR_X[0]) & (h[:, 0] < DOOR_X[1]) & (h[:, 1] > DOOR_Y[0] - 0.1)
    assert in_door.any()
    first_through = int(np.argmax(h[:, 1] > DOOR_Y[0]))
    # ...after a slack phase while they stood in the corridor beside it.
    beside = (
        (modes == SLACK)
        & (h[:, 0] > DOOR_X[0] - 1.0)
        & (h[:, 0] < DOOR_X[1])
        & (h[:, 1] < CORRIDOR_Y[1])
    )
    assert beside[:first_through].any()
    slack_idx = np.flatnonzero(beside[:first_through])
    assert np.all(w[slack_idx, 4] < m.leash_length + 1e-9)


def test_taut_only_plan_cannot_pass_the_side_doorway():
    scenario, grid, q0, goal = load()
    config = GlobalPlannerConfig(planner="lattice", taut_only=True)
    path = plan_global(grid, q0, goal, scenario.model, config)
    assert path.status == STATUS_UNREACHABLE
    assert path.reason.startswith(("no route for the pair", "no path found within"))


def test_taut_only_plan_reaches_the_corridor_end():
    # The same taut-only planner does solve the part a rigid guide can do.
    scenario, grid, q0, _ = load()
    config = GlobalPlannerConfig(planner="lattice", taut_only=True)
    leg = PersonGoal(12.5, 4.7, 0.5, 0.0)
    path = plan_global(grid, q0, leg, scenario.model, config)
    assert path.status == STATUS_OK, path.reason
    assert not np.any(path.modes == SLACK)

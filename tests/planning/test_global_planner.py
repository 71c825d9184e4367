"""The global planner: valid, model-consistent, timed paths on the bundled maps and on small
maps drawn here (a straight doorway, a 90 deg corridor junction, a furnished room, a dead end,
a goal beside a wall), the goal semantics (any heading, an infeasible heading relaxed with a
note, goal in a wall, off the map, no passage), avoided discs, and determinism."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest

from domain.config import ConfigError, from_dict
from domain.model import SLACK, TAUT, Q, person_position
from domain.occupancy_map import OccupancyGrid
from domain.scenario import Scenario
from planning.global_planner import (
    STATUS_GOAL_IN_COLLISION,
    STATUS_GOAL_OFF_MAP,
    STATUS_NO_PASSAGE,
    STATUS_OK,
    STATUS_START_INVALID,
    STATUS_UNREACHABLE,
    GlobalPlannerConfig,
    PersonGoal,
    plan_global,
    robot_goal,
)
from planning.lattice_planner import GOAL_RADIUS_SHARE
from planning.pair_motions import person_stretch, turn_inset
from scenarios.draw_maps import draw
from tests.conftest import SCENARIOS
from tests.planning.pair_checks import min_clearances, persons, replay_person_error

CONFIG = GlobalPlannerConfig(planner="lattice")  # lockstep budgets: expansions, no clock
MODEL = Scenario.load(SCENARIOS / "open_room").model


def load(name: str) -> tuple[Scenario, OccupancyGrid]:
    scenario = Scenario.load(SCENARIOS / name)
    return scenario, OccupancyGrid.load(scenario.map_path)


def person_goal(scenario: Scenario, *, heading: bool = True) -> PersonGoal:
    g = scenario.goal
    return PersonGoal(g.x, g.y, g.tolerance, g.theta if heading else None)


def with_blocks(grid: OccupancyGrid, blocks: list[tuple[float, float, float, float]]):
    """The grid with the rectangles (x0, x1, y0, y1) [m] made occupied (furniture)."""
    occ = grid.occupied.copy()
    r = grid.resolution
    for x0, x1, y0, y1 in blocks:
        occ[round(y0 / r) : round(y1 / r), round(x0 / r) : round(x1 / r)] = True
    return OccupancyGrid(occ, r, grid.origin, name=grid.name)


def straight_door(gap: float) -> OccupancyGrid:
    """Two 6.6 m x 7.6 m rooms, a wall at x 6.8..7.0 with a door `gap` wide centred on y = 4."""
    rooms = [(0.2, 6.8, 0.2, 7.8), (7.0, 13.8, 0.2, 7.8), (6.8, 7.0, 4 - gap / 2, 4 + gap / 2)]
    return draw((14.0, 8.0), rooms, f"door_{gap}")


def junction(width: float) -> OccupancyGrid:
    """A corridor `width` wide east along y = 1, then north at x = 10 after a 90 deg corner."""
    return draw(
        (11.0, 11.0), [(0.2, 10.0, 1.0, 1.0 + width), (10.0 - width, 10.0, 1.0, 10.0)], "junction"
    )


def check_path(grid, path, q0, goal: PersonGoal, cfg=CONFIG) -> None:
    """Clear, consistent with domain.model, timed, and ending with the person at the goal."""
    assert path.status == STATUS_OK, path.reason
    w, m = path.waypoints, MODEL
    assert w.shape[1] == 5 and len(w) == len(path.modes) == len(path.times) >= 2
    np.testing.assert_allclose(w[0], q0)
    robot, person, leash = min_clearances(grid, w)
    assert robot >= m.robot_radius + cfg.margin
    assert person >= m.person_radius + cfg.margin
    assert leash >= cfg.leash_clearance
    assert np.all(w[:, 4] <= m.leash_length + 1e-9) and np.all(w[:, 4] >= m.min_leash - 1e-9)
    steps = np.hypot(*np.diff(w[:, :2], axis=0).T)
    assert steps.max() <= cfg.waypoint_spacing + 1e-9
    assert path.length == pytest.approx(steps.sum(), rel=1e-6)
    assert set(np.unique(path.modes)) <= {SLACK, TAUT}
    assert replay_person_error(w, path.modes, m) < 0.01
    assert np.all(np.diff(path.times) >= 0.0) and path.times[0] == 0.0
    assert path.time_estimate_s == path.cost == pytest.approx(path.times[-1])
    end = persons(w[-1:])[0]
    assert math.hypot(end[0] - goal.x, end[1] - goal.y) <= GOAL_RADIUS_SHARE * goal.tolerance


def test_robot_goal_is_l0_ahead_of_the_person_goal():
    q = robot_goal(7.5, 4.0, math.pi / 2, MODEL)
    np.testing.assert_allclose(q, [7.5, 5.2, math.pi / 2, 0.0, 1.2], atol=1e-12)
    np.testing.assert_allclose(persons(q[None])[0], [7.5, 4.0], atol=1e-12)


@pytest.mark.parametrize("name", ["open_room", "straight_corridor"])
def test_path_is_clear_consistent_and_ends_at_the_goal(name):
    scenario, grid = load(name)
    q0, goal = scenario.initial_q(), person_goal(scenario)
    path = plan_global(grid, q0, goal, scenario.model, CONFIG)
    check_path(grid, path, q0, goal)
    np.testing.assert_allclose(path.waypoints[-1], robot_goal(goal.x, goal.y, goal.theta, MODEL))
    assert path.note == "" and path.reason == ""
    # A straight-line guide in open space: no detour beyond a few percent.
    assert path.length <= 1.05 * np.hypot(*(path.waypoints[-1, :2] - q0[:2]))
    # The time is the person's walk at the comfortable speed: nothing else happens here.
    walk = np.hypot(*np.diff(persons(path.waypoints), axis=0).T).sum()
    assert path.time_estimate_s == pytest.approx(walk / CONFIG.comfortable_speed)


def test_slack_start_is_planned_from_where_the_person_stands():
    scenario, grid = load("open_room")
    q0, goal = scenario.initial_q().copy(), person_goal(scenario)
    q0[4] = 0.8  # the person stands 0.8 m behind the robot
    path = plan_global(grid, q0, goal, scenario.model, CONFIG)
    check_path(grid, path, q0, goal)
    assert path.modes[0] == SLACK
    np.testing.assert_allclose(persons(path.waypoints[:2]), persons(q0[None]).repeat(2, 0))


def test_any_heading_goal_ends_where_the_route_arrives():
    scenario, grid = load("open_room")
    q0, goal = scenario.initial_q(), person_goal(scenario, heading=False)
    path = plan_global(grid, q0, goal, scenario.model, CONFIG)
    check_path(grid, path, q0, goal)
    assert path.note == ""
    # Straight on from a start that faces the goal: no turn at the end.
    assert abs(path.waypoints[-1, 2] - q0[2]) < 0.05


def test_infeasible_heading_is_relaxed_to_the_nearest_feasible_one_and_said():
    grid = draw((11.0, 7.0), [(0.2, 9.8, 0.2, 5.8)], "room")
    q0 = np.array([2.5, 3.0, 0.0, 0.0, 1.2])
    goal = PersonGoal(7.5, 5.3, 0.5, math.pi / 2)  # the robot l0 ahead would be in the wall
    path = plan_global(grid, q0, goal, MODEL, CONFIG)
    check_path(grid, path, q0, goal)
    assert path.note.startswith("heading 1.57 infeasible: planned to heading ")
    final_heading = float(path.note.split("planned to heading ")[1].split(",")[0])
    assert abs(math.cos(final_heading)) > 0.9  # along the wall, not into it
    assert path.waypoints[-1, 2] == pytest.approx(final_heading, abs=0.005)


def test_goal_in_a_wall_is_reported_with_its_coordinates():
    scenario, grid = load("paper_doorway")
    path = plan_global(grid, scenario.initial_q(), PersonGoal(10.0, 3.0), MODEL, CONFIG)
    assert path.status == STATUS_GOAL_IN_COLLISION
    assert path.reason.startswith("goal (10.00, 3.00) in collision") and "person" in path.reason
    assert len(path.waypoints) == 0


def test_goal_off_the_map_is_reported():
    scenario, grid = load("paper_doorway")
    path = plan_global(grid, scenario.initial_q(), PersonGoal(25.0, 4.0), MODEL, CONFIG)
    assert path.status == STATUS_GOAL_OFF_MAP
    assert "(25.00, 4.00) is off the map" in path.reason


@pytest.mark.parametrize("gap", [0.0, 0.5])
def test_no_passage_wide_enough_for_the_person_is_found_by_the_2d_wave(gap):
    grid = straight_door(gap)  # 0.5 m: the person (0.4 m) fits, not with its margins
    q0 = np.array([3.0, 4.0, 0.0, 0.0, 1.2])
    path = plan_global(grid, q0, PersonGoal(11.0, 4.0), MODEL, CONFIG)
    assert path.status == STATUS_NO_PASSAGE
    assert path.reason.startswith("no passage wide enough for the person")
    assert "(1.80, 4.00)" in path.reason and "(11.00, 4.00)" in path.reason


@pytest.mark.parametrize(
    "bad", [np.array([0.1, 0.1, 0.0, 0.0, 1.2]), np.array([4.0, np.nan, 0.0, 0.0, 1.2])]
)
def test_invalid_start_is_reported(bad):
    scenario, grid = load("paper_doorway")
    path = plan_global(grid, bad, person_goal(scenario), MODEL, CONFIG)
    assert path.status == STATUS_START_INVALID
    assert path.reason.startswith("start")


@pytest.mark.parametrize("gap", [0.8, 1.0])
def test_straight_doorway_on_the_line_to_the_goal_is_passed_directly(gap):
    grid = straight_door(gap)
    q0 = np.array([3.0, 4.0, 0.0, 0.0, 1.2])
    goal = PersonGoal(11.0, 4.0, 0.5, 0.0)
    path = plan_global(grid, q0, goal, MODEL, CONFIG)
    check_path(grid, path, q0, goal)
    h = persons(path.waypoints)
    assert np.all(np.diff(h[:, 0]) > -1e-9)  # never back: straight through the door
    assert np.all(np.abs(h[:, 1] - 4.0) < 0.05)
    assert np.all(path.modes == TAUT)


@pytest.mark.parametrize("width", [1.4, 1.6])
def test_corridor_junction_is_turned_taut_without_detour(width):
    grid = junction(width)
    q0 = np.array([2.5, 1.0 + width / 2, 0.0, 0.0, 1.2])
    goal = PersonGoal(10.0 - width / 2, 8.0, 0.5, math.pi / 2)
    path = plan_global(grid, q0, goal, MODEL, CONFIG)
    check_path(grid, path, q0, goal)
    assert np.all(path.modes == TAUT)
    h = persons(path.waypoints)
    walk = np.hypot(*np.diff(h, axis=0).T).sum()
    corner = (10.0 - width / 2, 1.0 + width / 2)  # the corridors' centre lines meet here
    along = math.dist(h[0], corner) + math.dist(corner, (goal.x, goal.y))
    assert walk <= 1.05 * along
    # Never back along either corridor: at most a swing out of the turn (measured 11-17 cm).
    for axis in (0, 1):
        assert np.max(np.maximum.accumulate(h[:, axis]) - h[:, axis]) < 0.25


def test_junction_too_narrow_for_the_pair_is_said_at_once():
    # 1.2 m: the person's centre keeps 0.3 m from each wall, so it has a 0.6 m lane, and the
    # robot l0 ahead of it cannot turn into the other corridor (taut or slack): the person's
    # 2-D wave passes, the pair's lattice is exhausted within a few hundred states.
    grid = junction(1.2)
    q0 = np.array([2.5, 1.6, 0.0, 0.0, 1.2])
    path = plan_global(grid, q0, PersonGoal(9.4, 8.0, 0.5, math.pi / 2), MODEL, CONFIG)
    assert path.status == STATUS_UNREACHABLE
    assert path.reason.startswith("no route for the pair: the person has a passage")
    assert path.exhausted and path.definite  # a proof on the lattice: not to be retried


def test_a_corner_door_flush_with_the_corridor_end_exhausts_the_lattice():
    # corner_door_left: the 0.9 m door ends the 1.6 m corridor. With the margin and the
    # look-up pad the person keeps 0.30 m from walls: a straight pull through the door starts
    # only from places between the lattice's pull lengths and headings (README, open issues),
    # and the S-shaped pull needs the room of a person trailing beyond l0 on both sides of the
    # jambs: the search ends exhausted, far inside its budget, and says so; cut short by a
    # smaller budget it is not final.
    scenario, grid = load("corner_door_left")
    q0, goal = scenario.initial_q(), person_goal(scenario)
    path = plan_global(grid, q0, goal, MODEL, CONFIG, leash_stiffness=450.0)
    assert path.status == STATUS_UNREACHABLE and path.exhausted and path.definite
    assert "the lattice is exhausted" in path.reason and "expanded" in path.reason
    cut = dataclasses.replace(CONFIG, max_expansions=2000)
    short = plan_global(grid, q0, goal, MODEL, cut, leash_stiffness=450.0)
    assert short.status == STATUS_UNREACHABLE and not short.exhausted and not short.definite
    assert short.reason == "no path found within 2000 expansions"


# Pair states just through door_straight_080's door, turned against it: pinched (3-7 lattice
# states reachable), found by sampling the door's surroundings.
PINCHED = [7.312, 4.206, 0.427, -0.262, 1.073]
PINCHED_FOR_GOOD = [7.524, 4.108, 0.252, -0.099, 1.033]


def test_a_pinched_pair_backs_toward_the_person_and_then_plans():
    scenario, grid = load("door_straight_080")
    goal = person_goal(scenario)
    q = np.array(PINCHED)
    stuck = plan_global(grid, q, goal, MODEL, dataclasses.replace(CONFIG, back_off_m=()))
    assert stuck.exhausted and "exhausted: all 3 states" in stuck.reason
    path = plan_global(grid, q, goal, MODEL, CONFIG)
    check_path(grid, path, q, goal)
    assert path.note.startswith("backed 0.30 m toward the person out of a pinch")
    back = path.waypoints[:3]  # 0.3 m in two steps, slack, the person standing
    assert np.all(path.modes[:2] == SLACK) and back[-1, 4] == pytest.approx(q[4] - 0.3)
    np.testing.assert_allclose(persons(back), persons(q[None].repeat(3, 0)), atol=1e-12)
    for_good = plan_global(grid, np.array(PINCHED_FOR_GOOD), goal, MODEL, CONFIG)
    assert for_good.exhausted and for_good.definite  # no back-off helps: the lattice's answer


def test_furnished_room_takes_the_direct_gap():
    room = draw((12.0, 8.0), [(0.2, 11.8, 0.2, 7.8)], "furnished")
    # Tables and shelves across the way: gaps 1.1 m on the line to the goal, 1.4 m elsewhere.
    tables = [(5.0, 5.6, 0.2, 3.45), (5.0, 5.6, 4.55, 6.4)]
    shelves = [(8.0, 8.8, 1.4, 3.4), (8.0, 8.8, 4.8, 7.8)]
    grid = with_blocks(room, tables + shelves)
    q0 = np.array([2.5, 4.0, 0.0, 0.0, 1.2])
    goal = PersonGoal(10.0, 4.0, 0.5, 0.0)
    path = plan_global(grid, q0, goal, MODEL, CONFIG)
    check_path(grid, path, q0, goal)
    h = persons(path.waypoints)
    assert np.all(np.abs(h[:, 1] - 4.0) < 0.3)  # the direct gaps, not the far ones
    assert path.length <= 1.05 * math.dist(q0[:2], path.waypoints[-1, :2])


def test_dead_end_on_the_line_is_avoided_for_the_way_round():
    rooms = [(0.2, 4.8, 0.2, 9.8), (11.2, 15.8, 0.2, 9.8)]
    corridors = [(4.8, 11.0, 3.2, 4.8), (4.8, 11.2, 8.0, 9.6)]  # the lower one ends blind
    grid = draw((16.0, 10.0), rooms + corridors, "dead_end")
    q0 = np.array([2.5, 4.0, 0.0, 0.0, 1.2])
    goal = PersonGoal(13.5, 4.0, 0.5, 0.0)
    path = plan_global(grid, q0, goal, MODEL, CONFIG)
    check_path(grid, path, q0, goal)
    h = persons(path.waypoints)
    in_dead_end = (h[:, 0] > 6.0) & (h[:, 0] < 11.0) & (h[:, 1] < 5.0)
    assert not in_dead_end.any()
    assert h[:, 1].max() > 8.0  # through the upper corridor


def test_avoided_discs_keep_the_person_out():
    scenario, grid = load("open_room")
    q0, goal = scenario.initial_q(), person_goal(scenario)
    straight = plan_global(grid, q0, goal, MODEL, CONFIG)
    mid = persons(straight.waypoints)[len(straight.waypoints) // 2]
    disc = (float(mid[0]), float(mid[1]), 0.6)
    path = plan_global(grid, q0, goal, MODEL, CONFIG, avoid=[disc])
    check_path(grid, path, q0, goal)
    # The person's path, sampled densely between waypoints, stays outside the disc.
    h = persons(path.waypoints)
    t = np.linspace(0.0, 1.0, 11)[:, None, None]
    dense = (h[:-1] + t * (h[1:] - h[:-1])).reshape(-1, 2)
    assert np.hypot(dense[:, 0] - disc[0], dense[:, 1] - disc[1]).min() >= disc[2] - 1e-9
    assert path.cost > straight.cost


def test_same_query_same_path_whatever_ran_before():
    scenario, grid = load("paper_doorway")
    q0, goal = scenario.initial_q(), person_goal(scenario)
    first = plan_global(grid, q0, goal, MODEL, CONFIG)
    other, other_grid = load("straight_corridor")
    plan_global(other_grid, other.initial_q(), person_goal(other), MODEL, CONFIG)
    plan_global(grid, q0, PersonGoal(5.0, 8.0), MODEL, CONFIG)
    second = plan_global(grid, q0, goal, MODEL, CONFIG)
    assert first.ok and np.array_equal(first.waypoints, second.waypoints)
    assert np.array_equal(first.modes, second.modes) and first.cost == second.cost


def test_ompl_option_repeats_its_path_after_other_plans():
    scenario, grid = load("paper_doorway")
    q0, goal = scenario.initial_q(), PersonGoal(12.5 - 1.2, 4.7, 0.5, 0.0)  # the first leg
    cfg = GlobalPlannerConfig(planner="rrtconnect", time_limit=5.0)
    first = plan_global(grid, q0, goal, MODEL, cfg)
    plan_global(grid, q0, PersonGoal(5.0, 8.0), MODEL, cfg)
    second = plan_global(grid, q0, goal, MODEL, cfg)
    check_path(grid, first, q0, goal, cfg)
    assert np.array_equal(first.waypoints, second.waypoints)


def test_a_search_resumed_in_pieces_finds_the_path_of_one_search():
    # The open list is kept when the budget cuts a search short: resumed with budgets of 500
    # expansions, the lattice search is the one it would have been with one large budget.
    # The lattice alone: with leaps, a first piece cut short starts the second, leaping search.
    scenario, grid = load("paper_doorway")
    q0, goal = scenario.initial_q(), person_goal(scenario)
    lattice = dataclasses.replace(CONFIG, leap_lengths=())
    whole = plan_global(grid, q0, goal, MODEL, lattice, leash_stiffness=450.0)
    piece = dataclasses.replace(lattice, max_expansions=500)
    path = plan_global(grid, q0, goal, MODEL, piece, leash_stiffness=450.0)
    pieces = 1
    while path.search is not None:
        assert path.reason == f"no path found within {500 * pieces} expansions"
        path = plan_global(grid, q0, goal, MODEL, piece, leash_stiffness=450.0, resume=path.search)
        pieces += 1
    assert pieces >= 3 and path.ok
    np.testing.assert_array_equal(path.waypoints, whole.waypoints)
    assert path.cost == whole.cost


def slanted_corridor(width: float, degrees: float) -> OccupancyGrid:
    """A 3.2 m square room round (2, 2), and from it a corridor `width` wide and 14 m long
    at `degrees` from the x axis."""
    res, n = 0.05, 360
    ys, xs = (np.mgrid[0:n, 0:n] + 0.5) * res
    a = math.radians(degrees)
    along = (xs - 2.0) * math.cos(a) + (ys - 2.0) * math.sin(a)
    across = -(xs - 2.0) * math.sin(a) + (ys - 2.0) * math.cos(a)
    free = (np.abs(across) < width / 2) & (along > -1.5) & (along < 14.0)
    free |= (np.abs(xs - 2.0) < 1.6) & (np.abs(ys - 2.0) < 1.6)
    return OccupancyGrid(~free, res, (0.0, 0.0), name="slanted_corridor")


@pytest.mark.parametrize("degrees", [41.0, 44.0])
def test_a_corridor_between_two_lattice_headings_is_passed_by_leaps(degrees):
    # 0.8 m wide, slanted between the lattice's headings (7.5 deg apart from the start's):
    # the lattice alone is exhausted at its mouth; leaping along the person's walk, the
    # second search passes it.
    grid = slanted_corridor(0.8, degrees)
    q0 = np.array([2.6, 2.0, 0.0, 0.0, 1.2])  # in the room, facing along x
    a = math.radians(degrees)
    goal = PersonGoal(2.0 + 12.5 * math.cos(a), 2.0 + 12.5 * math.sin(a), 0.5, None)
    alone = plan_global(grid, q0, goal, MODEL, dataclasses.replace(CONFIG, leap_lengths=()))
    assert alone.status == STATUS_UNREACHABLE and alone.exhausted
    path = plan_global(grid, q0, goal, MODEL, CONFIG)
    check_path(grid, path, q0, goal)  # clear, consistent with domain.model, timed


def test_swapped_order_in_a_dead_end_is_unreachable_within_the_budget():
    # A 0.7 m tunnel off a room: robot and person each fit, but not side by side, so the
    # robot (which leads) can never end up between the person and the way out.
    occ = np.ones((100, 200), dtype=bool)
    occ[10:90, 10:90] = False  # room, x 0.5..4.5
    occ[43:57, 90:180] = False  # tunnel y 2.15..2.85, x 4.5..9.0
    grid = OccupancyGrid(occ, 0.05, (0.0, 0.0), name="dead_end")
    q0 = np.array([3.0, 2.5, 0.0, 0.0, 1.2])
    cfg = GlobalPlannerConfig(planner="lattice", max_expansions=2000)
    path = plan_global(grid, q0, PersonGoal(8.5, 2.5, 0.5, math.pi), MODEL, cfg)
    assert path.status == STATUS_UNREACHABLE and not path.definite  # a budget, not a proof
    assert path.reason.startswith("no path found within 2000 expansions")
    reachable = plan_global(grid, q0, PersonGoal(6.1, 2.5, 0.5, 0.0), MODEL, cfg)
    check_path(grid, reachable, q0, PersonGoal(6.1, 2.5, 0.5, 0.0), cfg)


def test_config_loads_from_a_mapping_and_rejects_bad_values():
    cfg = from_dict(GlobalPlannerConfig, {"planner": "bitstar", "taut_only": True}, "planning")
    assert cfg.planner == "bitstar" and cfg.taut_only
    with pytest.raises(ConfigError, match="planner"):
        from_dict(GlobalPlannerConfig, {"planner": "dijkstra"}, "planning")
    with pytest.raises(ConfigError):
        from_dict(GlobalPlannerConfig, {"max_pull_angle": 2.0}, "planning")
    with pytest.raises(ConfigError):
        from_dict(GlobalPlannerConfig, {"heuristic_weight": 0.5}, "planning")


def test_start_inside_the_margin_is_planned_out_with_the_margin_left():
    scenario, grid = load("straight_corridor")  # free y in [1.0, 3.0]
    q0, goal = scenario.initial_q().copy(), person_goal(scenario)
    m = scenario.model
    # Robot and person (behind it, same y) 0.09 m beyond their footprints from the lower wall:
    # inside the 0.05 m margin plus the 0.05 m discretisation pad, outside the footprints.
    q0[1] = 1.0 + m.robot_radius + 0.09
    path = plan_global(grid, q0, goal, m, CONFIG)
    assert path.status == STATUS_OK, path.reason
    assert "inside the clearance margin" in path.note
    robot, person, _ = min_clearances(grid, path.waypoints)
    assert min(robot, person) >= m.robot_radius
    q0[1] = 1.0 + m.robot_radius - 0.02  # the footprints themselves reach into the wall
    assert plan_global(grid, q0, goal, m, CONFIG).status == STATUS_START_INVALID


def test_a_person_clear_of_a_jamb_by_less_than_the_pad_is_planned_out():
    # paper_doorway seed 4, the state at the stall (t = 42.6 s): the robot in the side door, the
    # person pulled to 0.225 m of the field from the left jamb (a 0.2 m radius; the bare
    # threshold with the look-up pad is 0.248 m). Refused, the pair stood until the timeout.
    scenario, grid = load("paper_doorway")
    m = scenario.model
    q0 = np.array([14.479, 6.367, 1.392, 0.435, 1.197])
    path = plan_global(grid, q0, person_goal(scenario), m, CONFIG)
    assert path.status == STATUS_OK, path.reason
    assert "inside the clearance margin" in path.note
    robot, person, _ = min_clearances(grid, path.waypoints)
    assert robot >= m.robot_radius and person >= m.person_radius
    # A person footprint reaching into the jamb (its field below the radius) stays invalid.
    q_in = q0.copy()
    q_in[3] += 0.03  # the person swung 3.6 cm further toward the jamb
    xh, yh = person_position(Q(*q_in))
    assert float(grid.distance_at(xh, yh, blocked=True)) < m.person_radius
    assert plan_global(grid, q_in, person_goal(scenario), m, CONFIG).status == STATUS_START_INVALID


def test_a_taut_leash_stretched_under_the_pull_is_planned_from_l0():
    # The hybrid state reports the measured l in [l0, l0 + max_stretch] when taut; a replan
    # from such a state used to fail ("start leash length 1.30 m") while the pair stood.
    scenario, grid = load("open_room")
    m = scenario.model
    q0 = scenario.initial_q().copy()
    q0[4] = m.leash_length + 0.1
    path = plan_global(grid, q0, person_goal(scenario), m, CONFIG)
    assert path.status == STATUS_OK, path.reason
    assert path.waypoints[0, 4] == pytest.approx(m.leash_length)
    assert np.allclose(path.waypoints[0, :4], q0[:4])
    q0[4] = m.leash_length + m.max_stretch + 0.05  # beyond what leash and arm give
    assert plan_global(grid, q0, person_goal(scenario), m, CONFIG).status == STATUS_START_INVALID


def test_a_person_nearer_than_min_leash_is_planned_from_with_the_robot_stepping_back():
    # A robot nearer its person than min_leash (held-out aces_route_03, offset person: a slack
    # walk round the person at min_leash ended at an estimated 0.47 m) used to be refused
    # ("start leash length 0.47 m") at every replan while the pair stood, to the timeout. The
    # robot steps back; no walk of the plan takes it nearer the person than it starts.
    scenario, grid = load("open_room")
    m = scenario.model
    q0 = scenario.initial_q().copy()
    q0[4] = m.min_leash - 0.03
    path = plan_global(grid, q0, person_goal(scenario), m, CONFIG)
    assert path.status == STATUS_OK, path.reason
    assert np.allclose(path.waypoints[0], q0)
    w = path.waypoints
    px, py = person_position(Q(*w[0]))
    k = int(np.argmax(path.modes == TAUT))  # the walk out before the first pull
    assert k > 0
    seg = w[: k + 1, :2]
    along = np.linspace(0.0, 1.0, 50)[:, None]
    points = np.vstack([a + along * (b - a) for a, b in itertools.pairwise(seg)])
    assert np.hypot(points[:, 0] - px, points[:, 1] - py).min() >= q0[4] - 1e-6
    q0[4] = 0.0  # the robot on the person: no state at all
    assert plan_global(grid, q0, person_goal(scenario), m, CONFIG).status == STATUS_START_INVALID


def test_times_charge_slack_moves_and_switches():
    scenario, grid = load("open_room")
    q0, goal = scenario.initial_q().copy(), person_goal(scenario)
    q0[4] = 0.8
    path = plan_global(grid, q0, goal, scenario.model, CONFIG)
    assert path.ok
    w, modes, t = path.waypoints, path.modes, path.times
    k = int(np.argmax(modes == TAUT))  # the first taut waypoint: the switch
    robot_walk = np.hypot(*np.diff(w[: k + 1, :2], axis=0).T).sum()
    assert t[k] == pytest.approx(robot_walk / CONFIG.reposition_speed)
    h = np.column_stack(person_position(Q(*w[k : k + 2].T)))
    step = math.dist(h[0], h[1]) / CONFIG.comfortable_speed
    assert t[k + 1] - t[k] == pytest.approx(step + CONFIG.switch_penalty_s)


# --- the person trailing beyond l0 under the pull ---------------------------------------------
def trailing_person(robot: np.ndarray, person: np.ndarray, distance: float) -> np.ndarray:
    """Where a person starting at `person`, who walks toward the robot and stays `distance`
    behind it once the leash is taut, goes as the robot follows the (N, 2) points `robot` (a
    tractrix, traced every centimetre)."""
    h = np.array(person, dtype=float)
    out = []
    for a, b in itertools.pairwise(robot):
        n = max(1, math.ceil(math.dist(a, b) / 0.01))
        for i in range(1, n + 1):
            r = a + (b - a) * i / n
            gap = math.dist(h, r)
            if gap > distance:
                h = r + (h - r) * distance / gap
            out.append(h.copy())
    return np.array(out)


def test_person_stretch_is_the_tension_band_top_over_the_stiffness():
    speed = CONFIG.comfortable_speed
    top = MODEL.beta1 * speed + MODEL.beta2 + MODEL.sigma
    assert person_stretch(MODEL, speed, 450.0) == pytest.approx(top / 450.0)
    assert person_stretch(MODEL, speed, math.inf) == 0.0
    with pytest.raises(ValueError):
        person_stretch(MODEL, speed, 0.0)


@pytest.mark.parametrize("radius", [1.2, 2.0, 4.0])
def test_turn_inset_bounds_a_trailing_person_on_a_circle(radius):
    # The model's person walks a circle of `radius`, the robot l0 ahead on its tangent; a
    # person trailing l0 + 0.19 m behind that robot settles on a smaller circle, from outside.
    l0, stretch = MODEL.leash_length, 0.19
    robot_radius = math.hypot(radius, l0)
    a = np.linspace(0.0, 4.0 * math.pi, 4000)
    robot = np.column_stack([robot_radius * np.cos(a), robot_radius * np.sin(a)])
    behind = robot[0] - (l0 + stretch) * np.array([0.0, 1.0])  # on the tangent, behind
    h = trailing_person(robot, behind, l0 + stretch)
    r = np.hypot(h[:, 0], h[:, 1])
    inset = turn_inset(radius, l0, stretch)
    assert 0.0 < inset < radius
    assert r[-1] == pytest.approx(radius - inset, abs=0.01)  # settled
    assert r.min() >= radius - inset - 0.01  # never further in: a bound on the arc
    assert turn_inset(radius, l0, 0.0) == 0.0


@pytest.mark.parametrize("width", [1.4, 1.8])
def test_a_trailing_person_keeps_its_margin_at_a_taut_corner(width):
    # At the identified stiffness (the default sim person's arm in series with the leash) the
    # person trails ~0.19 m beyond l0 and cuts the junction's corner deeper than the model's
    # person; planned for it, the trailing person keeps the margin (without: 0.22-0.24 m).
    grid = junction(width)
    q0 = np.array([2.5, 1.0 + width / 2, 0.0, 0.0, 1.2])
    goal = PersonGoal(10.0 - width / 2, 8.0, 0.5, math.pi / 2)
    need = MODEL.person_radius + CONFIG.margin
    stretch = person_stretch(MODEL, CONFIG.comfortable_speed, 450.0)

    def trailing_clearance(stiffness: float) -> float:
        path = plan_global(grid, q0, goal, MODEL, CONFIG, leash_stiffness=stiffness)
        check_path(grid, path, q0, goal)
        w = path.waypoints
        h = trailing_person(w[:, :2], persons(w[:1])[0], MODEL.leash_length + stretch)
        return float(grid.distance_at(h[:, 0], h[:, 1], blocked=True).min())

    assert trailing_clearance(math.inf) < need
    assert trailing_clearance(450.0) >= need


def test_a_rigid_guide_takes_up_a_slack_start_first():
    # The taut-only baseline refused every slack start, and a mission's first state is slack
    # (a leash at exactly l0 pulls with no force): it never left its start on the suite.
    scenario, grid = load("open_room")
    q = scenario.initial_q()
    q = np.array([q[0] - 0.1, q[1], q[2], q[3], q[4] - 0.1])  # 0.1 m of slack, person as before
    rigid = dataclasses.replace(CONFIG, taut_only=True)
    goal = person_goal(scenario)
    path = plan_global(grid, q, goal, MODEL, rigid)
    check_path(grid, path, q, goal, rigid)
    assert path.note.startswith("took up 0.10 m of slack")
    assert path.modes[0] == SLACK and np.all(path.modes[1:] == TAUT)
    assert path.waypoints[1, 4] == pytest.approx(MODEL.leash_length)


def test_a_slack_leash_round_a_corner_is_straightened_by_the_first_walk():
    # s_bend with the `offset` person, the state at t = 38.1 s: the robot round the first
    # bend on a slack leash whose line passes the corner closer than the bare footprint allows
    # (a leash draped round a jamb). Refused as "leash crosses an obstacle", every replan
    # failed and the pair stood 80 s to the timeout.
    scenario, grid = load("s_bend")
    m = scenario.model
    q0 = np.array([8.0801, 1.8384, -0.297, 0.1653, 1.1691])
    path = plan_global(grid, q0, person_goal(scenario), m, CONFIG)
    assert path.status == STATUS_OK, path.reason
    assert "leash round a corner" in path.note
    assert path.modes[0] == SLACK  # the robot walks round the standing person first
    robot, person, _ = min_clearances(grid, path.waypoints)
    assert robot >= m.robot_radius and person >= m.person_radius
    # The same pair on a taut leash would pull the person into the corner: still refused.
    taut = q0.copy()
    taut[4] = m.leash_length
    assert plan_global(grid, taut, person_goal(scenario), m, CONFIG).status == STATUS_START_INVALID

"""The scenario suite: every bundled scenario loads, says what it tests, starts where the pair
can stand, and the drawn maps equal their layouts in scenarios/draw_maps.py."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from domain.occupancy_map import OccupancyGrid
from domain.scenario import Pose2, Scenario
from runtime.cli import UserError
from scenarios import catalog, crop_map, random_routes
from scenarios.draw_maps import LAYOUTS, draw_layout
from tests.conftest import SCENARIOS

BUNDLED = catalog.find(SCENARIOS)


@pytest.mark.parametrize("name", sorted(BUNDLED))
def test_every_scenario_loads_and_its_start_is_valid(name):
    path = BUNDLED[name]
    s = Scenario.load(path)
    assert s.name == name
    first = path.read_text().splitlines()[0]
    assert first.startswith("# ") and len(first) > 20, "the first line says what it tests"
    grid = OccupancyGrid.load(s.map_path)
    assert s.start_problems(grid) == []
    assert grid.distance_at(s.goal.x, s.goal.y, blocked=True) > s.model.person_radius


@pytest.mark.parametrize("name", sorted(LAYOUTS))
def test_drawn_maps_match_their_layout(name):
    m = OccupancyGrid.load(BUNDLED[name].parent / "map.yaml")
    np.testing.assert_array_equal(m.occupied, draw_layout(name).occupied)


def test_at_least_fourteen_new_scenarios_and_two_real_buildings():
    real = [n for n in BUNDLED if n.startswith("real_")]
    assert len(BUNDLED) - 3 >= 14 and len(real) >= 2


@pytest.mark.parametrize("name", sorted(n for n in BUNDLED if n.startswith("real_")))
def test_real_maps_are_small_text_maps(name):
    s = Scenario.load(BUNDLED[name])
    pgm = s.map_path.with_suffix(".pgm")
    assert pgm.read_bytes()[:2] == b"P2"
    assert OccupancyGrid.load(s.map_path).resolution >= 0.05
    assert pgm.stat().st_size < 1_500_000


def test_start_problems_are_found():
    s = Scenario.load(BUNDLED["door_straight_080"])
    grid = OccupancyGrid.load(s.map_path)
    in_wall = dataclasses.replace(s, start=Pose2(6.9, 6.0, 0.0))  # robot in the door's wall
    assert any("robot" in p for p in in_wall.start_problems(grid))
    # robot just past the wall, person behind it in the start room: the leash crosses the wall
    # (the door is at y 3.6-4.4)
    through = dataclasses.replace(s, start=Pose2(7.5, 6.0, 0.0))
    problems = through.start_problems(grid)
    assert any("leash" in p for p in problems)
    off = dataclasses.replace(s, start=Pose2(-3.0, 4.0, 0.0))
    assert any("off the map" in p for p in off.start_problems(grid))


def test_catalog_errors_name_the_problem(tmp_path):
    with pytest.raises(catalog.CatalogError, match="no such folder"):
        catalog.find(tmp_path / "nothere")
    with pytest.raises(catalog.CatalogError, match="no sub-folder holds"):
        catalog.find(tmp_path)
    with pytest.raises(catalog.CatalogError, match="no scenario named nope"):
        catalog.select(BUNDLED, ["nope"])
    assert list(catalog.select(BUNDLED, ["s_bend", "dead_end"])) == ["s_bend", "dead_end"]


def test_crop_keeps_thin_walls_when_coarsening_and_closes_the_map():
    occ = np.zeros((40, 60), dtype=bool)
    occ[:, 31] = True  # a one-cell wall at x = 1.55-1.60 (0.05 m cells)
    unknown = np.zeros_like(occ)
    unknown[30:, :10] = True
    grid = OccupancyGrid(occ, 0.05, (0.0, 0.0), unknown)
    out = crop_map.crop(grid, (0.0, 3.0, 0.0, 2.0), resolution=0.1)
    assert out.resolution == pytest.approx(0.1) and out.occupied.shape == (20, 30)
    assert out.occupied[:, 15].all() and not out.occupied[5:15, 16:29].any()
    assert out.unknown[15:, :5].all()
    closed = crop_map.crop(grid, (0.0, 3.0, 0.0, 2.0), resolution=0.1, unknown_as_wall=True)
    assert closed.occupied[15:, :5].all() and not closed.unknown.any()
    assert closed.occupied[0].all() and closed.occupied[:, -1].all()
    with pytest.raises(ValueError, match="whole multiple"):
        crop_map.crop(grid, (0.0, 3.0, 0.0, 2.0), resolution=0.07)


def test_random_routes_are_valid_walkable_and_repeat_for_a_seed(tmp_path):
    """Routes drawn on a real building load as scenarios, start valid with the pair room
    around both, have a person's walk of the asked length to the goal, and are the same for
    the same seed (and not for another)."""
    from planning.footprint import Footprint
    from planning.global_planner import GlobalPlannerConfig
    from planning.person_reach import PersonReach

    map_path = SCENARIOS / "real_intel" / "map.yaml"
    paths = random_routes.draw_routes(map_path, tmp_path / "a", 3, 8.0, 15.0, 0.6, seed=4)
    again = random_routes.draw_routes(map_path, tmp_path / "b", 3, 8.0, 15.0, 0.6, seed=4)
    other = random_routes.draw_routes(map_path, tmp_path / "c", 3, 8.0, 15.0, 0.6, seed=5)
    text = [p.read_text().splitlines()[2:] for p in paths]  # past the note (it names the folder)
    assert text == [p.read_text().splitlines()[2:] for p in again]
    assert text != [p.read_text().splitlines()[2:] for p in other]
    grid = OccupancyGrid.load(map_path)
    cfg = GlobalPlannerConfig()
    for p in paths:
        s = Scenario.load(p)
        assert s.name.startswith("real_intel_route_") and s.goal.theta is None
        assert p.read_text().startswith("# Tests: a route drawn at random on real_intel")
        assert s.start_problems(grid) == []
        px, py = s.person_start_xy()
        for x, y in ((px, py), (s.start.x, s.start.y), (s.goal.x, s.goal.y)):
            assert grid.distance_at(x, y, blocked=True) >= 0.6 - 1e-9
        fp = Footprint(grid, s.model, cfg.margin, cfg.leash_clearance)
        reach = PersonReach(grid, fp.person_grid, fp.person_threshold,
                            (s.goal.x, s.goal.y), 0.1)  # fmt: skip
        assert 8.0 <= reach.distance(px, py) <= 15.0


@pytest.mark.parametrize(
    "args, message",
    [
        (["/no/such/map.yaml", "--out", "x"], "no such file"),
        ([str(SCENARIOS / "open_room" / "map.yaml"), "--out", "x", "--count", "0"], "--count"),
        (
            [
                str(SCENARIOS / "open_room" / "map.yaml"),
                "--out",
                "x",
                "--min-m",
                "50",
                "--max-m",
                "60",
            ],
            "no route",
        ),
    ],
)
def test_random_routes_bad_input_is_one_line(args, message, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(UserError, match=message):
        random_routes.main(args)

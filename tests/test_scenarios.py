"""The scenario suite: every bundled scenario loads, says what it tests, starts where the pair
can stand, and the drawn maps equal their layouts in scenarios/draw_maps.py."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from core.occupancy_map import OccupancyGrid
from core.scenario import Pose2, Scenario
from scenarios import catalog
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
    assert catalog.start_problems(s, grid) == []
    assert grid.distance_at(s.goal.x, s.goal.y, blocked=True) > s.model.person_radius


@pytest.mark.parametrize("name", sorted(LAYOUTS))
def test_drawn_maps_match_their_layout(name):
    m = OccupancyGrid.load(BUNDLED[name].parent / "map.yaml")
    np.testing.assert_array_equal(m.occupied, draw_layout(name).occupied)


def test_at_least_fourteen_new_scenarios():
    assert len(BUNDLED) - 3 >= 14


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
    assert any("robot" in p for p in catalog.start_problems(in_wall, grid))
    # robot just past the wall, person behind it in the start room: the leash crosses the wall
    # (the door is at y 3.6-4.4)
    through = dataclasses.replace(s, start=Pose2(7.5, 6.0, 0.0))
    problems = catalog.start_problems(through, grid)
    assert any("leash" in p for p in problems)
    off = dataclasses.replace(s, start=Pose2(-3.0, 4.0, 0.0))
    assert any("off the map" in p for p in catalog.start_problems(off, grid))


def test_catalog_errors_name_the_problem(tmp_path):
    with pytest.raises(catalog.CatalogError, match="no such folder"):
        catalog.find(tmp_path / "nothere")
    with pytest.raises(catalog.CatalogError, match="no sub-folder holds"):
        catalog.find(tmp_path)
    with pytest.raises(catalog.CatalogError, match="no scenario named nope"):
        catalog.select(BUNDLED, ["nope"])
    assert list(catalog.select(BUNDLED, ["s_bend", "dead_end"])) == ["s_bend", "dead_end"]

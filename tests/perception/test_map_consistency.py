"""The doubled-wall measures of map consistency on small synthetic grids: in one map, and
between visits (a wall seen again beside itself)."""

from __future__ import annotations

import numpy as np
import pytest

from domain.occupancy_map import OccupancyGrid
from mapping.consistency import double_wall_share, offset_wall_share


def _grid(wall_rows: list[int], free_rows: range) -> OccupancyGrid:
    """100 x 100 cells of 5 cm: horizontal walls on `wall_rows`, `free_rows` seen free, the
    rest unknown."""
    occ = np.zeros((100, 100), dtype=bool)
    unknown = np.ones_like(occ)
    unknown[free_rows.start : free_rows.stop] = False
    for r in wall_rows:
        occ[r, 10:90] = True
    unknown &= ~occ
    return OccupancyGrid(occ, 0.05, (0.0, 0.0), unknown, "t")


def test_one_wall_is_consistent():
    assert double_wall_share(_grid([50], range(0, 50))) == 0.0


def test_a_wall_seen_twice_apart_is_doubled():
    # Passes 20 cm apart: the first pass saw free space up to the farther line.
    share = double_wall_share(_grid([46, 50], range(0, 50)))
    assert share > 0.8


def test_a_thick_wall_seen_from_both_sides_is_not_doubled():
    grid = _grid([46, 50], range(0, 46))
    grid.unknown[51:] = False  # the far side seen from the next room; inside never
    assert double_wall_share(grid) == 0.0


def test_a_corridor_is_not_a_double_wall():
    # Two walls 1.5 m apart, free between: farther than a misalignment could be.
    assert double_wall_share(_grid([20, 50], range(21, 50))) == 0.0


def _visit(wall_rows: list[int], free_rows: list[range]) -> OccupancyGrid:
    """A visit's grid as `_grid`, free space in several bands."""
    grid = _grid(wall_rows, range(0, 0))
    for rows in free_rows:
        grid.unknown[rows.start : rows.stop] = False
    grid.unknown &= ~grid.occupied
    return grid


APART = [(0.0, 30.0), (100.0, 130.0)]  # time spans of two visits 70 s apart [s]


def test_a_wall_seen_offset_on_a_later_visit_is_flagged():
    # The second visit, 0.2 m off, sees the wall where the first saw free space.
    first, later = _visit([50], [range(0, 50)]), _visit([46], [range(0, 46)])
    found = offset_wall_share([first, later], APART)
    assert found.pairs == 2
    assert found.share > 0.8
    assert found.coincident == 0
    assert np.allclose(np.abs(found.offsets), 0.2)


def test_a_wall_offset_beyond_the_first_visits_view_is_flagged_too():
    # The later pose error puts the wall behind the first visit's: the first wall is then
    # in the later visit's free space.
    first, later = _visit([46], [range(0, 46)]), _visit([50], [range(0, 50)])
    assert offset_wall_share([first, later], APART).share > 0.8


def test_furniture_seen_by_both_visits_is_not_flagged():
    # A shelf 0.3 m before the wall, the wall seen between its legs: a double wall in the
    # map, but both visits see both lines where they are.
    visits = [_visit([44, 50], [range(0, 44), range(45, 50)]) for _ in range(2)]
    assert double_wall_share(visits[0]) > 0.8
    found = offset_wall_share(visits, APART)
    assert found.share == 0.0
    assert found.compared > 0 and found.coincident == found.compared


def test_a_thick_wall_seen_from_each_side_by_one_visit_is_not_flagged():
    front, back = _visit([46], [range(0, 46)]), _visit([50], [range(51, 100)])
    assert offset_wall_share([front, back], APART).share == 0.0


def test_visits_close_in_time_are_not_compared():
    first, later = _visit([50], [range(0, 50)]), _visit([46], [range(0, 46)])
    found = offset_wall_share([first, later], [(0.0, 30.0), (30.0, 60.0)], min_separation=60)
    assert found.pairs == 0 and found.share == 0.0


def test_visits_must_share_a_frame():
    other = OccupancyGrid(np.zeros((10, 10), dtype=bool), 0.05, (0.0, 0.0))
    with pytest.raises(ValueError, match="frame"):
        offset_wall_share([_visit([50], [range(0, 50)]), other], APART)


def test_a_wall_only_one_visit_saw_behind_shared_furniture_is_not_flagged():
    # The second visit saw the shelf but not the wall behind it: the shelf is no twin of the
    # wall, the first visit has it too.
    both = _visit([44, 50], [range(0, 44), range(45, 50)])
    shelf_only = _visit([44], [range(0, 44)])
    assert offset_wall_share([both, shelf_only], APART).share == 0.0

"""The doubled-wall measure of map consistency on small synthetic grids."""

from __future__ import annotations

import numpy as np

from domain.occupancy_map import OccupancyGrid
from mapping.consistency import double_wall_share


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

"""The local MPC's obstacle circles (planning/obstacles.py): shared ones spread along walls,
and each knot's own circle on the blocked cell nearest to it."""

from __future__ import annotations

import numpy as np

from domain.occupancy_map import OccupancyGrid
from planning.config import ObstacleConfig
from planning.obstacles import FAR, ObstacleSelector


def _grid(blocks: list[tuple[int, int, int, int]]) -> OccupancyGrid:
    """A 6 x 4 m room of 0.1 m cells with the blocks (row0, row1, col0, col1) occupied."""
    occ = np.zeros((40, 60), dtype=bool)
    for r0, r1, c0, c1 in blocks:
        occ[r0:r1, c0:c1] = True
    return OccupancyGrid(occ, 0.1, (0.0, 0.0))


def test_shared_circles_spread_along_a_straight_wall():
    cfg = ObstacleConfig()
    grid = _grid([(0, 10, 0, 60)])  # a wall along y = 1.0
    path = np.column_stack([np.linspace(0.5, 5.5, 16), np.full(16, 1.35)])
    circles = ObstacleSelector(grid, cfg).select(path)
    xs = np.sort(circles[circles[:, 0] < FAR / 2, 0])
    assert len(xs) == cfg.count
    assert np.diff(xs).min() >= cfg.spacing - 1e-9  # no two beside each other on a wall


def test_each_points_own_circle_is_its_nearest_blocked_cell_however_far():
    grid = _grid([(9, 13, 27, 31), (38, 40, 0, 60)])  # an object, and a wall along y = 3.8
    sel = ObstacleSelector(grid, ObstacleConfig(search_radius=1.0))
    rng = np.random.default_rng(0)
    points = np.column_stack([rng.uniform(0.0, 6.0, 50), rng.uniform(0.0, 3.7, 50)])
    circles = sel.nearest_each(points)
    blocked = np.argwhere(grid.occupied)
    centres = np.column_stack(grid.cell_center(blocked[:, 0], blocked[:, 1]))
    nearest = np.linalg.norm(points[:, None] - centres[None], axis=2).min(axis=1)
    assert np.allclose(np.linalg.norm(points - circles[:, :2], axis=1), nearest)
    assert np.all(circles[:, 2] == sel.cell_radius)
    assert nearest.max() > 1.0  # some lie beyond the search radius and still get a real cell


def test_the_shared_circles_can_leave_out_the_corner_a_path_passes_nearest():
    """Why each knot has its own circle: a 0.4 m object the path passes along its top, where
    the cell nearest the first points and the one nearest the later ones are closer than the
    spacing (the held-out Intel route where a robot touched such an object)."""
    grid = _grid([(9, 13, 27, 31)])  # x 2.7-3.1, y 0.9-1.3
    sel = ObstacleSelector(grid, ObstacleConfig())
    knots = np.array([[2.39, 1.49], [2.54, 1.51], [2.71, 1.58], [2.90, 1.55], [3.05, 1.56]])
    shared = sel.select(knots)[:, :2]
    own = sel.nearest_each(knots)[:, :2]
    to_shared = np.linalg.norm(knots[:, None] - shared[None], axis=2).min(axis=1)
    to_own = np.linalg.norm(knots - own, axis=1)
    assert (to_shared - to_own).max() > ObstacleConfig().margin  # a corner no shared circle guards

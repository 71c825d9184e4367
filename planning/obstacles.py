"""Nearby obstacles for the local MPC's collision constraints (architecture §4):
||x_k - x_obs|| >= d + r + r_obs for the robot and likewise for the person.

A map has thousands of occupied cells; the MPC takes a fixed, small number of circles per
footprint so that its problem keeps one size and compiles once. Per solve, the occupied
(and unknown) cells near the predicted path are ranked by their distance to it and picked
greedily with a minimum spacing, so that the circles spread along the nearest walls instead
of piling up at one corner. Unused slots are parked far away. Spread circles can leave a
small object's cell between two of them unconstrained, so each knot can also have its own
circle: the cell nearest to that knot's guessed position (`nearest_each`).
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

from domain.occupancy_map import OccupancyGrid
from planning.config import ObstacleConfig

FAR = 1e3  # a parked (unused) circle's coordinate [m]


class ObstacleSelector:
    """Caches the blocked cells' centres of one grid and picks circles near a path."""

    def __init__(self, grid: OccupancyGrid, cfg: ObstacleConfig) -> None:
        self.grid = grid
        self.cfg = cfg
        blocked = grid.occupied | grid.unknown
        # Only cells on an obstacle's boundary can be nearest to a free point.
        inner = ndimage.binary_erosion(blocked, border_value=1)
        rows, cols = np.nonzero(blocked & ~inner)
        cx, cy = grid.cell_center(rows, cols)
        # Column-major: `select` filters x and y as contiguous columns.
        self.cells = np.asfortranarray(np.column_stack([cx, cy]), dtype=float)
        # A cell is a square; the circle around it must cover its corners.
        self.cell_radius = grid.resolution * np.sqrt(0.5)
        self._tree = cKDTree(self.cells) if self.cells.size else None

    def nearest_each(self, points: np.ndarray) -> np.ndarray:
        """(M, 3) circles: for each of the (M, 2) `points` the cell nearest to it, however far
        (a real obstacle is never a wrong constraint; circles parked 1 km away held a cold
        solve at its iteration cap, measured, the mechanism not traced)."""
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        out = np.tile([FAR, FAR, 0.0], (len(pts), 1))
        if self.cells.size == 0 or pts.size == 0:
            return out
        _, nearest = self._tree.query(pts)
        out[:, :2] = self.cells[nearest]
        out[:, 2] = self.cell_radius
        return out

    def select(self, points: np.ndarray) -> np.ndarray:
        """(count, 3) circles (x, y, r) nearest to the (M, 2) `points`, parked when unused.
        Squared distances on coordinate columns: a local solve does this twice, and the
        row-wise norms took 0.21 ms where these take 0.08 (the same circles on 866 calls)."""
        cfg = self.cfg
        out = np.tile([FAR, FAR, 0.0], (cfg.count, 1))
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        if self.cells.size == 0 or pts.size == 0:
            return out
        lo, hi = pts.min(axis=0) - cfg.search_radius, pts.max(axis=0) + cfg.search_radius
        x, y = self.cells[:, 0], self.cells[:, 1]
        box = (x >= lo[0]) & (x <= hi[0]) & (y >= lo[1]) & (y <= hi[1])
        cx, cy = x[box], y[box]
        dx, dy = cx[:, None] - pts[:, 0], cy[:, None] - pts[:, 1]
        d2 = (dx * dx + dy * dy).min(axis=1, initial=np.inf)
        near = d2 <= cfg.search_radius**2
        cx, cy, d2 = cx[near], cy[near], d2[near]
        if d2.size == 0:
            return out
        # Greedy picks never look past the nearest few hundred cells.
        keep = min(len(d2), 50 * cfg.count)
        order = np.argpartition(d2, keep - 1)[:keep]
        order = order[np.argsort(d2[order])]
        cx, cy = cx[order], cy[order]
        alive = np.ones(len(cx), dtype=bool)
        i = 0
        for n in range(cfg.count):
            out[n] = (cx[i], cy[i], self.cell_radius)
            ex, ey = cx - cx[i], cy - cy[i]
            alive &= ex * ex + ey * ey >= cfg.spacing**2
            rest = np.flatnonzero(alive[i + 1 :])
            if rest.size == 0:
                break
            i += 1 + int(rest[0])
        return out

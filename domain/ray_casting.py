"""Exact ray casting against an occupancy grid's wall cells (used by `OccupancyGrid.ray_cast`,
the sim's lidar and its depth camera). It is several times faster than sphere tracing and, unlike
it, never steps past the corner of a wall cell on a grazing ray: the work is proportional to the
number of wall *faces* near the sensor, not to the steps along each ray.

Only occupied cells with a non-occupied 4-neighbour can be hit first (a ray enters an occupied
region through a face), so those boundary cells are kept. Per cast, each cell within range is
mapped to the interval of ray angles its circumscribed circle covers, the (cell, ray) pairs are
expanded with one `searchsorted`, and each pair is intersected exactly with the cell's square
(slab test); the nearest hit per ray wins. Conventions: np.inf when nothing is hit within
max_range, unknown cells are transparent, leaving the map is no hit.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from domain.occupancy_map import OccupancyGrid

TWO_PI = 2 * math.pi


class WallCaster:
    def __init__(self, grid: OccupancyGrid) -> None:
        occ = grid.occupied
        pad = np.pad(occ, 1, constant_values=False)
        open_side = ~pad[:-2, 1:-1] | ~pad[2:, 1:-1] | ~pad[1:-1, :-2] | ~pad[1:-1, 2:]
        rows, cols = np.nonzero(occ & open_side)
        cx, cy = grid.cell_center(rows, cols)
        self.cx = np.asarray(cx, dtype=float)
        self.cy = np.asarray(cy, dtype=float)
        self.half = 0.5 * grid.resolution
        self.reach = math.sqrt(2) * self.half  # circumscribed radius of a cell

    def cast(self, x: float, y: float, angles: np.ndarray, max_range: float) -> np.ndarray:
        """Range [m] along each world angle (ascending, spanning at most 2 pi) from (x, y)."""
        angles = np.asarray(angles, dtype=float)
        out = np.full(angles.shape, np.inf)
        dx, dy = self.cx - x, self.cy - y
        near = dx * dx + dy * dy < (max_range + self.reach) ** 2
        dx, dy = dx[near], dy[near]
        if dx.size == 0 or angles.size == 0:
            return out
        dist = np.hypot(dx, dy)
        half_width = np.arcsin(np.minimum(1.0, self.reach / np.maximum(dist, 1e-9)))
        rel = (np.arctan2(dy, dx) - angles[0]) % TWO_PI  # cell bearing from the first ray
        rays = angles - angles[0]
        cells, firsts, counts = [], [], []
        for shift in (0.0, -TWO_PI, TWO_PI):  # intervals that wrap around the first ray
            lo = np.searchsorted(rays, rel + shift - half_width, side="left")
            hi = np.searchsorted(rays, rel + shift + half_width, side="right")
            keep = hi > lo
            cells.append(np.flatnonzero(keep))
            firsts.append(lo[keep])
            counts.append((hi - lo)[keep])
        cell = np.concatenate(cells)
        count = np.concatenate(counts)
        total = int(count.sum())
        if total == 0:
            return out
        start = np.cumsum(count) - count
        ray = np.repeat(np.concatenate(firsts) - start, count) + np.arange(total)
        cell = np.repeat(cell, count)
        # Slab test of each (ray, cell square) pair; rays are unit vectors from (x, y).
        c = np.cos(angles)[ray]
        s = np.sin(angles)[ray]
        c = np.where(np.abs(c) < 1e-12, 1e-12, c)
        s = np.where(np.abs(s) < 1e-12, 1e-12, s)
        px, py = dx[cell], dy[cell]
        h = self.half
        tx1, tx2 = (px - h) / c, (px + h) / c
        ty1, ty2 = (py - h) / s, (py + h) / s
        t_near = np.maximum(np.minimum(tx1, tx2), np.minimum(ty1, ty2))
        t_far = np.minimum(np.maximum(tx1, tx2), np.maximum(ty1, ty2))
        hit = (t_near <= t_far) & (t_far >= 0.0)
        np.minimum.at(out, ray[hit], np.maximum(t_near[hit], 0.0))
        out[out > max_range] = np.inf
        return out

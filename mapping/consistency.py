"""Map consistency without ground truth (issue 14): a map built from a trajectory that went wrong
somewhere shows the same wall twice, two parallel lines a hand's width apart with space seen free
between them (the wall as seen on the first pass, and again on a later, misaligned one). A real
wall seen from both sides has its faces apart too, but nothing was ever seen inside it.

`double_wall_share` is the share of occupied cells whose neighbourhood holds such a second,
parallel wall line: along the cell's wall normal (from the structure tensor of the occupied
cells), past its own line, at least one free cell and then an occupied cell of the same
orientation within `max_gap`.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from domain.occupancy_map import OccupancyGrid


def _wall_normals(occupied: np.ndarray, sigma_cells: float) -> tuple[np.ndarray, np.ndarray]:
    """Per cell: the angle of the local wall normal [rad] and the coherence [0, 1] of the
    occupied cells' structure tensor (1 = a clean line, 0 = a blob or a corner)."""
    occ = occupied.astype(np.float64)
    gx = ndimage.sobel(ndimage.gaussian_filter(occ, 1.0), axis=1)
    gy = ndimage.sobel(ndimage.gaussian_filter(occ, 1.0), axis=0)
    jxx = ndimage.gaussian_filter(gx * gx, sigma_cells)
    jyy = ndimage.gaussian_filter(gy * gy, sigma_cells)
    jxy = ndimage.gaussian_filter(gx * gy, sigma_cells)
    angle = 0.5 * np.arctan2(2 * jxy, jxx - jyy)  # dominant gradient: across the wall
    trace = jxx + jyy
    coherence = np.sqrt((jxx - jyy) ** 2 + 4 * jxy**2) / np.maximum(trace, 1e-12)
    return angle, coherence


def double_wall_share(
    grid: OccupancyGrid,
    *,
    max_gap: float = 0.5,
    own_line: float = 0.1,
    parallel_tolerance: float = math.radians(15),
    min_coherence: float = 0.5,
) -> float:
    """Share [0, 1] of occupied cells with a second parallel wall line beside them, beyond
    their own line (up to `own_line` thick) and a free gap, within `max_gap` [m]."""
    occ = np.asarray(grid.occupied, dtype=bool)
    n_occ = int(occ.sum())
    if n_occ == 0:
        return 0.0
    unknown = grid.unknown if grid.unknown is not None else np.zeros_like(occ)
    free = ~occ & ~unknown
    res = grid.resolution
    angle, coherence = _wall_normals(occ, sigma_cells=max(1.0, 0.1 / res))
    rows, cols = np.nonzero(occ & (coherence > min_coherence))
    a = angle[rows, cols]
    nx, ny = np.cos(a), np.sin(a)
    h, w = occ.shape
    steps = np.arange(1, math.ceil(max_gap / res) + 1)
    doubled = np.zeros(len(rows), dtype=bool)
    for sign in (1.0, -1.0):
        seen_free = np.zeros(len(rows), dtype=bool)  # a free cell past the own line
        alive = np.ones(len(rows), dtype=bool)
        for k in steps:
            r = np.rint(rows + sign * k * ny).astype(np.int64)
            c = np.rint(cols + sign * k * nx).astype(np.int64)
            alive &= (r >= 0) & (r < h) & (c >= 0) & (c < w)
            r, c = np.where(alive, r, 0), np.where(alive, c, 0)
            is_occ, is_free = occ[r, c], free[r, c]
            parallel = (np.abs(np.cos(angle[r, c] - a)) > math.cos(parallel_tolerance)) & (
                coherence[r, c] > min_coherence
            )
            hit = alive & seen_free & is_occ
            doubled |= hit & parallel
            alive &= ~hit & (is_occ | is_free)  # the first wall past the gap, or unknown: stop
            alive &= seen_free | ~is_occ | (k * res <= own_line)  # a thick wall, not a gap
            seen_free |= alive & is_free
    return float(doubled.sum() / n_occ)

"""The person's walking distance to the goal over the inflated map: a 2-D Dijkstra (DESIGN
section 4). It is the lattice search's heuristic (the pair's person must walk at least this far)
and the planner's instant reachability test: a start whose cell the goal's wave never reaches
has no passage wide enough for the person.

The map is pooled to cells of about `resolution` (a coarse cell is free when any of its map
cells leaves the person's centre clear of `threshold`: optimistic, so that the heuristic stays a
lower bound and "unreachable" is never said of a reachable goal). Moves are 16-connected
(knight moves too: within 2.7 % of the straight-line distance in any direction, so that the
heuristic does not favour some headings); a move needs the cells it crosses free, so no wave
leaks through a wall's corner.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from core.occupancy_map import OccupancyGrid


def _moves() -> list[tuple[int, int, list[tuple[int, int]]]]:
    """(d_row, d_col, the cells a move crosses besides its ends) for 16-connectivity."""
    out = []
    for dr in range(-2, 3):
        for dc in range(-2, 3):
            if (dr, dc) == (0, 0) or math.gcd(dr, dc) != 1:
                continue
            sr, sc = (dr > 0) - (dr < 0), (dc > 0) - (dc < 0)
            if abs(dr) == abs(dc):  # diagonal: both cells beside it
                crossed = [(dr, 0), (0, dc)]
            elif abs(dc) == 2:
                crossed = [(0, sc), (dr, sc)]
            elif abs(dr) == 2:
                crossed = [(sr, 0), (sr, dc)]
            else:
                crossed = []
            out.append((dr, dc, crossed))
    return out


_MOVES = _moves()


class PersonReach:
    """Distance [m] the person's centre walks from any point to `goal`, inf where it cannot."""

    def __init__(
        self,
        grid: OccupancyGrid,
        person_field: np.ndarray,  # (H, W) clearance of the person's centre [m] (with avoids)
        threshold: float,  # the clearance the person's centre needs [m]
        goal: tuple[float, float],  # [m]
        resolution: float,  # coarse cell size [m]
    ) -> None:
        k = max(1, round(resolution / grid.resolution))
        self._k = k
        self._cell = k * grid.resolution
        self._ox, self._oy = grid.origin
        h, w = grid.height, grid.width
        hc, wc = -(-h // k), -(-w // k)
        padded = np.zeros((hc * k, wc * k), dtype=bool)
        padded[:h, :w] = person_field >= threshold
        free = padded.reshape(hc, k, wc, k).any(axis=(1, 3))
        self._hc, self._wc = hc, wc
        self.free = free
        index = np.full(free.shape, -1, dtype=np.int64)
        index[free] = np.arange(int(free.sum()))
        rows, cols, weights = [], [], []
        for dr, dc, crossed in _MOVES:
            ok = free & _shifted(free, dr, dc)
            for cr, cc in crossed:  # no corner cutting
                ok &= _shifted(free, cr, cc)
            src = index[ok]
            dst = _shifted(index, dr, dc, fill=-1)[ok]
            rows.append(src)
            cols.append(dst)
            weights.append(np.full(src.size, self._cell * math.hypot(dr, dc)))
        n = int(free.sum())
        dist = np.full(free.shape, np.inf)
        goal_cell = self.cell(*goal)
        if goal_cell is not None and free[goal_cell]:
            graph = csr_matrix(
                (np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))),
                shape=(n, n),
            )
            dist[free] = dijkstra(graph, directed=True, indices=int(index[goal_cell]))
        self.distance_grid = dist
        self._flat: list[float] = dist.ravel().tolist()

    def cell(self, x: float, y: float) -> tuple[int, int] | None:
        """(row, col) of the coarse cell at a world point, None off the map."""
        row = math.floor((y - self._oy) / self._cell)
        col = math.floor((x - self._ox) / self._cell)
        if 0 <= row < self._hc and 0 <= col < self._wc:
            return row, col
        return None

    def distance(self, x: float, y: float) -> float:
        """The person's walking distance from (x, y) to the goal [m]; inf if it cannot."""
        row = math.floor((y - self._oy) / self._cell)  # as `cell`: `//` rounds differently
        col = math.floor((x - self._ox) / self._cell)
        if 0 <= row < self._hc and 0 <= col < self._wc:
            return self._flat[row * self._wc + col]
        return math.inf


def _shifted(a: np.ndarray, dr: int, dc: int, fill=False) -> np.ndarray:
    """b[r, c] = a[r + dr, c + dc] (fill outside)."""
    out = np.full(a.shape, fill, dtype=a.dtype)
    h, w = a.shape
    out[max(0, -dr) : h - max(0, dr), max(0, -dc) : w - max(0, dc)] = a[
        max(0, dr) : h - max(0, -dr), max(0, dc) : w - max(0, -dc)
    ]
    return out

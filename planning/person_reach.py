"""The person's walking distance to the goal over the inflated map: a 2-D Dijkstra (architecture
§4). It is the lattice search's heuristic (the pair's person must walk at least this far)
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

from domain.occupancy_map import OccupancyGrid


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
_STEPS = [(dr, dc, crossed, math.hypot(dr, dc)) for dr, dc, crossed in _MOVES]


class PersonReach:
    """Distance [m] the person's centre walks from any point to `goal`, inf where it cannot."""

    def __init__(
        self,
        grid: OccupancyGrid,
        # (H s, W s) clearance of the person's centre [m] (with avoids) on the grid's cells
        # split s x s (a Footprint's `person_grid`)
        person_field: np.ndarray,
        threshold: float,  # the clearance the person's centre needs [m]
        goal: tuple[float, float],  # [m]
        resolution: float,  # coarse cell size [m]
    ) -> None:
        field_cell = grid.resolution * grid.height / person_field.shape[0]
        k = max(1, round(resolution / field_cell))
        self._cell = k * field_cell
        self._ox, self._oy = grid.origin
        h, w = person_field.shape
        hc, wc = -(-h // k), -(-w // k)
        padded = np.zeros((hc * k, wc * k), dtype=bool)
        padded[:h, :w] = person_field >= threshold
        free = padded.reshape(hc, k, wc, k).any(axis=(1, 3))
        self._hc, self._wc = hc, wc
        dist = np.full(free.shape, np.inf)
        goal_cell = self.cell(*goal)
        if goal_cell is not None and free[goal_cell]:
            dist[free] = _walk(free, self._cell, goal_cell)
        self.distance_grid = dist
        self._flat: list[float] = dist.ravel().tolist()
        self._ahead: dict[tuple[int, float], tuple[float, float]] = {}

    def cell(self, x: float, y: float) -> tuple[int, int] | None:
        """(row, col) of the coarse cell at a world point, None off the map."""
        row = math.floor((y - self._oy) / self._cell)
        col = math.floor((x - self._ox) / self._cell)
        if 0 <= row < self._hc and 0 <= col < self._wc:
            return row, col
        return None

    def cell_center(self, row: int, col: int) -> tuple[float, float]:
        """The world point at the centre of a coarse cell."""
        return self._ox + (col + 0.5) * self._cell, self._oy + (row + 0.5) * self._cell

    def ahead(self, x: float, y: float, walk: float) -> tuple[float, float] | None:
        """The centre of the coarse cell the person's shortest walk from (x, y) to the goal
        reaches after `walk` [m] (the goal's cell when that is nearer), None where there is
        no walk. Each step goes to the neighbour the Dijkstra reached this cell from."""
        cell = self.cell(x, y)
        if cell is None:
            return None
        wc, flat = self._wc, self._flat
        index = cell[0] * wc + cell[1]
        left = flat[index]
        if left == math.inf:
            return None
        key = (index, walk)
        if key not in self._ahead:
            stop = max(0.0, left - walk)
            row, col = cell
            while flat[row * wc + col] > stop + 1e-9:
                row, col = self._predecessor(row, col)
            self._ahead[key] = self.cell_center(row, col)
        return self._ahead[key]

    def _predecessor(self, row: int, col: int) -> tuple[int, int]:
        """The neighbour on the shortest walk from (row, col) to the goal."""
        wc, hc, flat = self._wc, self._hc, self._flat
        best, out = math.inf, (row, col)
        for dr, dc, crossed, length in _STEPS:
            r, c = row + dr, col + dc
            if not (0 <= r < hc and 0 <= c < wc):
                continue
            if any(flat[(row + a) * wc + col + b] == math.inf for a, b in crossed):
                continue
            d = flat[r * wc + c] + length * self._cell
            if d < best:
                best, out = d, (r, c)
        return out

    def distance(self, x: float, y: float) -> float:
        """The person's walking distance from (x, y) to the goal [m]; inf if it cannot."""
        row = math.floor((y - self._oy) / self._cell)  # as `cell`: `//` rounds differently
        col = math.floor((x - self._ox) / self._cell)
        if 0 <= row < self._hc and 0 <= col < self._wc:
            return self._flat[row * self._wc + col]
        return math.inf


def _walk(free: np.ndarray, cell: float, goal: tuple[int, int]) -> np.ndarray:
    """Dijkstra from `goal` over the free cells (in row-major order of `free`): every free cell
    has one slot per move in a fixed-width CSR graph, an infinite weight where the move is
    blocked (no sorting or conversion: the graph is built in a few vectorised steps)."""
    h, w = free.shape
    pad = 2  # moves reach 2 cells: a frame of blocked cells keeps every index in range
    wp = w + 2 * pad
    framed = np.zeros((h + 2 * pad, wp), dtype=bool)
    framed[pad:-pad, pad:-pad] = free
    flat = framed.ravel()
    index = np.full(flat.size, -1, dtype=np.int64)
    cells = np.flatnonzero(flat)
    index[cells] = np.arange(cells.size)
    targets = np.empty((cells.size, len(_MOVES)), dtype=np.int64)
    weights = np.empty((cells.size, len(_MOVES)))
    for j, (dr, dc, crossed) in enumerate(_MOVES):
        ok = flat[cells + dr * wp + dc]
        for cr, cc in crossed:  # no corner cutting
            ok &= flat[cells + cr * wp + cc]
        targets[:, j] = np.where(ok, index[cells + dr * wp + dc], np.arange(cells.size))
        weights[:, j] = np.where(ok, cell * math.hypot(dr, dc), np.inf)
    n = cells.size
    graph = csr_matrix(
        (weights.ravel(), targets.ravel(), np.arange(0, n * len(_MOVES) + 1, len(_MOVES))),
        shape=(n, n),
    )
    source = int(index[(goal[0] + pad) * wp + goal[1] + pad])
    return dijkstra(graph, directed=True, indices=source)

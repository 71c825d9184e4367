"""Validity of a robot-person configuration on the occupancy grid (architecture §4): the robot
footprint, the person footprint and (beyond the paper) the leash segment between them, all
checked against the grid's precomputed `blocked_distance` field (unknown counts as blocked,
off the map is blocked).

Speed is the point (architecture §8): OMPL calls these from Python thousands of times per
plan, so the field is flattened once into a Python list and every check is float arithmetic
plus one integer index, never a numpy allocation. Segments are sphere-traced: the field's
value at a sample bounds how far the next sample may be, so a leash in open space costs two
or three look-ups.

Conservative discretisation: a look-up returns the field at the centre of a cell no larger than
`LOOKUP_CELL` (the map's cells split where they are larger), up to cell/sqrt(2) from the query
point, and traced samples lie up to `step` apart. Every threshold therefore adds cell/sqrt(2)
+ step/2 to the clearance asked for, so a pass guarantees the clearance at every point of a
traced segment, not only at its samples. The guarantee is on the field's own terms: a cell
centre's distance to the nearest blocked centre less half a cell, which for a diagonal
neighbour exceeds the distance to its square's corner by up to 0.21 cell (0.01 m on 0.05 m
cells), well inside a map's own error.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from domain.model import ModelParams
from domain.occupancy_map import OccupancyGrid

# The largest cell a Footprint looks its field up on [m]. Maps built at 0.1 m are looked up on
# 0.05 m cells: on their own cells the pad was 0.096 m, and a person in a 0.9 m gap of a real
# building (held-out mit_route_02) had every pull toward the goal refused by 0.035 m.
LOOKUP_CELL = 0.05


def lookup_subdivision(grid: OccupancyGrid) -> int:
    """How many times a Footprint splits the grid's cells along each axis."""
    return max(1, math.ceil(grid.resolution / LOOKUP_CELL - 1e-6))  # float32 from LCM


def person_field(
    grid: OccupancyGrid, avoid: Sequence[tuple[float, float, float]], k: int = 1
) -> np.ndarray:
    """The blocked-distance field for the person's centre, on cells k times finer than the grid's:
    as the grid's, but also no closer to the edge of an avoided disc (x, y, radius) than to a
    wall, 0 inside one."""
    field = grid.blocked_distance_refined(k)
    if not avoid:
        return field
    res = grid.resolution / k
    ox, oy = grid.origin
    xs = ox + (np.arange(field.shape[1])[None, :] + 0.5) * res
    ys = oy + (np.arange(field.shape[0])[:, None] + 0.5) * res
    out = field.copy()
    for cx, cy, radius in avoid:
        np.minimum(out, np.maximum(np.hypot(xs - cx, ys - cy) - radius, 0.0), out=out)
    return out


def _field_list(grid: OccupancyGrid, k: int) -> list[float]:
    """The grid's blocked-distance field on cells k times finer, flattened to a Python list,
    memoised on the grid: the planner builds Footprints at every plan, and flattening a
    building's fine field takes ~40 ms."""
    memo = grid.__dict__.setdefault("_footprint_field_lists", {})
    if k not in memo:
        memo[k] = grid.blocked_distance_refined(k).ravel().tolist()
    return memo[k]


def _person_field_list(
    grid: OccupancyGrid, avoid: tuple[tuple[float, float, float], ...], k: int
) -> tuple[np.ndarray, list[float]]:
    """`person_field` and its flattened list, memoised on the grid for the last few avoided
    sets: one plan builds up to three Footprints with the same discs (the relaxed start's
    among them), and a building's fine field takes tens of ms to redo."""
    if not avoid:
        return grid.blocked_distance_refined(k), _field_list(grid, k)
    memo = grid.__dict__.setdefault("_footprint_person_fields", {})
    key = (k, avoid)
    if key not in memo:
        if len(memo) >= 4:
            memo.pop(next(iter(memo)))
        field = person_field(grid, avoid, k)
        field.setflags(write=False)
        memo[key] = (field, field.ravel().tolist())
    return memo[key]


class Footprint:
    """Clearance tests for the robot disk, the person disk and the leash segment; the person
    also keeps out of the `avoid` discs (x, y, radius) of its centre."""

    def __init__(
        self,
        grid: OccupancyGrid,
        params: ModelParams,
        margin: float,  # clearance d beyond each footprint radius [m]
        leash_clearance: float,  # clearance the leash line keeps from walls [m]
        avoid: Sequence[tuple[float, float, float]] = (),
    ) -> None:
        k = lookup_subdivision(grid)
        cell = grid.resolution / k
        self._field = _field_list(grid, k)
        # (H k, W k) the person's field the look-ups read [m]: the person's 2-D walk is
        # planned on the same (planning.person_reach).
        discs = tuple((float(x), float(y), float(r)) for x, y, r in avoid)  # the memo's key
        self.person_grid, self._person_field = _person_field_list(grid, discs, k)
        self._width, self._height = grid.width * k, grid.height * k
        self._ox, self._oy = grid.origin
        self._inv_res = 1.0 / cell
        self.step = 0.5 * grid.resolution  # the shortest step of a traced segment or motion [m]
        # A look-up's distance to its cell centre, cell/sqrt(2), plus half the traced step.
        pad = cell * math.sqrt(0.5) + 0.5 * self.step
        self.pad = pad
        self.robot_threshold = params.robot_radius + margin + pad  # on the field value [m]
        self.person_threshold = params.person_radius + margin + pad
        self.leash_threshold = leash_clearance + pad

    def distance(self, x: float, y: float) -> float:
        """The blocked-distance field at a world point [m]; 0 off the map."""
        return self._lookup(self._field, x, y)

    def person_distance(self, x: float, y: float) -> float:
        """As `distance`, with the avoided discs counted as walls [m]."""
        return self._lookup(self._person_field, x, y)

    def _lookup(self, field: list[float], x: float, y: float) -> float:
        col = int((x - self._ox) * self._inv_res)
        row = int((y - self._oy) * self._inv_res)
        if x < self._ox or y < self._oy or col >= self._width or row >= self._height:
            return 0.0
        return field[row * self._width + col]

    def segment_slack(
        self, x0: float, y0: float, x1: float, y1: float, threshold: float, *, person=False
    ) -> float:
        """min over a traced segment of (field - threshold) [m]; negative means blocked; the
        person's field (with the avoided discs) when `person`.

        Sphere tracing: a sample with field value f proves a ball of radius f - pad clear, so
        the next sample may be up to f - threshold + step/2 further on (at least `step`)."""
        dx, dy = x1 - x0, y1 - y0
        length = math.hypot(dx, dy)
        inv = 1.0 / length if length > 1e-12 else 0.0
        ux, uy = dx * inv, dy * inv
        # distance() inlined: this loop is the planner's innermost one.
        field = self._person_field if person else self._field
        width, height = self._width, self._height
        ox, oy, inv_res, step = self._ox, self._oy, self._inv_res, self.step
        t = 0.0
        worst = math.inf
        while True:
            x, y = x0 + t * ux - ox, y0 + t * uy - oy
            col, row = int(x * inv_res), int(y * inv_res)
            if x < 0.0 or y < 0.0 or col >= width or row >= height:
                return -threshold
            s = field[row * width + col] - threshold
            if s < 0.0:
                return s
            if s < worst:
                worst = s
            if t >= length:
                return worst
            t += s + 0.5 * step if s > 0.5 * step else step
            if t > length:
                t = length

    def robot_slack(self, x: float, y: float) -> float:
        return self.distance(x, y) - self.robot_threshold

    def person_slack(self, x: float, y: float) -> float:
        return self.person_distance(x, y) - self.person_threshold

    def leash_slack(self, px: float, py: float, rx: float, ry: float) -> float:
        return self.segment_slack(px, py, rx, ry, self.leash_threshold)

    def ends_clear(self, px: float, py: float, rx: float, ry: float) -> bool:
        """The person's and the robot's disks clear (not the leash between): a search's quick
        test of a motion's end before the motion itself is traced."""
        ox, oy, inv_res, width = self._ox, self._oy, self._inv_res, self._width
        col, row = int((px - ox) * inv_res), int((py - oy) * inv_res)
        if px < ox or py < oy or col >= width or row >= self._height:
            return False
        if self._person_field[row * width + col] < self.person_threshold:
            return False
        col, row = int((rx - ox) * inv_res), int((ry - oy) * inv_res)
        if rx < ox or ry < oy or col >= width or row >= self._height:
            return False
        return self._field[row * width + col] >= self.robot_threshold

    def pair_slack(self, px: float, py: float, rx: float, ry: float, inset: float = 0.0) -> float:
        """min of the robot, person and leash slacks [m], the person's `inset` [m] tighter;
        negative means in collision."""
        # The two look-ups inlined (`_lookup`): every search edge's samples come here.
        ox, oy, inv_res, width = self._ox, self._oy, self._inv_res, self._width
        col, row = int((rx - ox) * inv_res), int((ry - oy) * inv_res)
        if rx < ox or ry < oy or col >= width or row >= self._height:
            return -self.robot_threshold
        dr = self._field[row * width + col]
        col, row = int((px - ox) * inv_res), int((py - oy) * inv_res)
        if px < ox or py < oy or col >= width or row >= self._height:
            return -self.person_threshold
        dp = self._person_field[row * width + col]
        s = dr - self.robot_threshold
        sp = dp - self.person_threshold - inset
        if sp < s:
            s = sp
        if s < 0.0:
            return s
        # Every leash point is within half the leash of an end, so the field there is at least
        # (dp + dr - length) / 2: when that leaves the leash more slack than s, s is the min.
        if 0.5 * (dp + dr - math.hypot(rx - px, ry - py)) - self.leash_threshold >= s:
            return s
        return min(s, self.leash_slack(px, py, rx, ry))

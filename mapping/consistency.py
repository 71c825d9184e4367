"""Map consistency without ground truth (issue 14): a map built from a trajectory that went wrong
somewhere shows the same wall twice, two parallel lines a hand's width apart with space seen free
between them (the wall as seen on the first pass, and again on a later, misaligned one). A real
wall seen from both sides has its faces apart too, but nothing was ever seen inside it.

`double_wall_share` is the share of occupied cells whose neighbourhood holds such a second,
parallel wall line: along the cell's wall normal (from the structure tensor of the occupied
cells), past its own line, at least one free cell and then an occupied cell of the same
orientation within `max_gap`.

It cannot tell misalignment from structure: furniture before a wall, a railing before the
hall behind it, a glass wall with returns from both of its faces, are two parallel lines in one
map too. On MIT CSAIL (9.6 % doubled) 61 % of the doubled cells are doubled already in the map
of one 30 s stretch of the log, 32 % in one of 5 s (ACES: 47 % in 30 s; Intel: 16 %).
`offset_wall_share` asks the question that separates them: the log cut into visits, does a
later visit see a wall of an earlier one where it was (structure, aligned), or beside it,
parallel, 0.1-0.5 m off (the same wall at a different pose: misalignment)? Of the wall cells
a visit 60 s or more later saw again: MIT 1.7 %, ACES 0.6 %, Intel 4.5 % (room visits off by
0.1-0.3 m late in the log); with a revisited 10-15 % of the log moved 0.2 m or turned 2 deg,
MIT 8.5-9.4 %, ACES 2.3-6.6 %, Intel 7.4-10 % (`bench.slam`; README, 12-25).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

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


def double_wall_share(grid: OccupancyGrid, **options: float) -> float:
    """Share [0, 1] of occupied cells with a second parallel wall line beside them, beyond
    their own line (up to `own_line` thick) and a free gap, within `max_gap` [m]; `options`
    as for `double_wall_cells`."""
    n_occ = int(np.count_nonzero(grid.occupied))
    if n_occ == 0:
        return 0.0
    return float(double_wall_cells(grid, **options).sum() / n_occ)


def double_wall_cells(
    grid: OccupancyGrid,
    *,
    max_gap: float = 0.5,
    own_line: float = 0.1,
    parallel_tolerance: float = math.radians(15),
    min_coherence: float = 0.5,
) -> np.ndarray:
    """(H, W) bool: the occupied cells `double_wall_share` counts, to see where they are."""
    occ = np.asarray(grid.occupied, dtype=bool)
    out = np.zeros_like(occ)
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
    out[rows[doubled], cols[doubled]] = True
    return out


@dataclass(frozen=True)
class OffsetWalls:
    """What `offset_wall_share` found, summed over the ordered pairs of visits it compared."""

    share: float  # flagged / compared [0, 1]
    flagged: int  # wall cells with an offset twin in the other visit and no coincident wall
    compared: int  # wall cells the other visit saw again (a wall within a cell, free, a twin)
    coincident: int  # of those: the other visit has a wall within one cell
    seen_through: int  # of those: seen free by the other visit, no twin (moved, opened)
    pairs: int  # ordered pairs of visits compared
    flagged_mask: np.ndarray  # (H, W) bool: cells flagged against any other visit
    offsets: np.ndarray  # (flagged,) signed distance to each twin along the wall normal [m]
    per_pair: list[tuple[int, int, int, int]]  # (visit a, visit b, flagged, compared)


@dataclass(frozen=True)
class _Visit:
    occupied: np.ndarray
    free: np.ndarray
    normal: np.ndarray  # wall normal angle per cell [rad]
    line: np.ndarray  # a clean line there (coherent structure tensor)
    near: np.ndarray  # a wall within one cell
    seen_box: tuple[int, int, int, int]  # rows and columns it saw: r0, r1, c0, c1


def _visit(grid: OccupancyGrid, min_coherence: float) -> _Visit:
    occ = np.asarray(grid.occupied, dtype=bool)
    unknown = grid.unknown if grid.unknown is not None else np.zeros_like(occ)
    angle, coherence = _wall_normals(occ, sigma_cells=max(1.0, 0.1 / grid.resolution))
    seen = occ | ~unknown
    rows, cols = np.flatnonzero(seen.any(axis=1)), np.flatnonzero(seen.any(axis=0))
    box = (rows[0], rows[-1], cols[0], cols[-1]) if len(rows) else (0, -1, 0, -1)
    return _Visit(
        occ,
        ~occ & ~unknown,
        angle,
        coherence > min_coherence,
        ndimage.binary_dilation(occ, structure=np.ones((3, 3), dtype=bool)),
        tuple(int(v) for v in box),  # type: ignore[arg-type]
    )


def _twins(
    a: _Visit,
    b: _Visit,
    rows: np.ndarray,
    cols: np.ndarray,
    k_min: int,
    k_max: int,
    cos_parallel: float,
) -> np.ndarray:
    """Per wall cell (rows, cols) of `a` without a wall of `b` within a cell: the signed step
    count [cells] along its normal to the nearest twin in `b` (0: none)."""
    h, w = a.occupied.shape
    th = a.normal[rows, cols]
    nx, ny = np.cos(th), np.sin(th)
    best = np.zeros(len(rows), dtype=np.int64)
    for sign in (1, -1):
        crossed_free = b.free[rows, cols].copy()  # seen free on the way, by a or b
        for k in range(1, k_max + 1):
            r = np.rint(rows + sign * k * ny).astype(np.int64)
            c = np.rint(cols + sign * k * nx).astype(np.int64)
            inside = (r >= 0) & (r < h) & (c >= 0) & (c < w)
            r, c = np.where(inside, r, 0), np.where(inside, c, 0)
            crossed_free |= inside & (a.free[r, c] | b.free[r, c])
            if k < k_min:
                continue
            twin = (
                inside
                & b.occupied[r, c]
                & b.line[r, c]
                & ~a.near[r, c]
                & crossed_free
                & (np.abs(np.cos(b.normal[r, c] - th)) > cos_parallel)
            )
            # The nearer of the two sides wins: on the second side, only if nearer.
            twin &= (best == 0) | (k < np.abs(best))
            best[twin] = sign * k
    return best


def offset_wall_share(
    visits: Sequence[OccupancyGrid],
    spans: Sequence[tuple[float, float]],
    *,
    min_separation: float = 60.0,
    min_offset: float = 0.1,
    max_offset: float = 0.5,
    parallel_tolerance: float = math.radians(15),
    min_coherence: float = 0.5,
) -> OffsetWalls:
    """Misalignment between visits, told apart from structure (`double_wall_share` cannot:
    furniture before a wall, a railing, a glass wall are two parallel lines in one map too).

    `visits`: grids of one frame, each rendered at the final poses from one stretch of the log
    (time span `spans[k]` [s]; `mapping.slam.render_visits`). For every ordered pair of visits
    at least `min_separation` [s] apart (closer ones share the front end's local map, so they
    agree by construction), a wall cell of visit a is flagged when visit b has no wall within
    one cell of it but a parallel wall `min_offset`..`max_offset` [m] along its normal, where
    a has no wall, with space seen free by a or b on the way: the same wall, seen twice at
    different poses. Structure that stood still is seen where it stood by every visit
    (coincident), however many lines it makes; a wall seen from both sides has nothing seen
    free inside it. `share`: flagged over the wall cells the other visit saw again."""
    if len(visits) != len(spans):
        raise ValueError("one time span per visit")
    if not visits:
        return OffsetWalls(0.0, 0, 0, 0, 0, 0, np.zeros((0, 0), dtype=bool), np.zeros(0), [])
    shape, origin, res = visits[0].occupied.shape, visits[0].origin, visits[0].resolution
    if any(v.occupied.shape != shape or v.origin != origin or v.resolution != res for v in visits):
        raise ValueError("visits must share one frame")
    vs = [_visit(v, min_coherence) for v in visits]
    k_min = max(1, math.ceil(min_offset / res - 1e-9))
    k_max = math.floor(max_offset / res + 1e-9)
    pad = k_max + 1
    mask = np.zeros(shape, dtype=bool)
    offsets: list[np.ndarray] = []
    per_pair: list[tuple[int, int, int, int]] = []
    flagged_n = compared_n = coincident_n = through_n = 0
    for ia, ib in itertools.permutations(range(len(vs)), 2):
        if max(spans[ib][0] - spans[ia][1], spans[ia][0] - spans[ib][1]) < min_separation:
            continue
        a, b = vs[ia], vs[ib]
        rows, cols = np.nonzero(a.occupied & a.line)
        r0, r1, c0, c1 = b.seen_box
        near_b = (rows >= r0 - pad) & (rows <= r1 + pad) & (cols >= c0 - pad) & (cols <= c1 + pad)
        rows, cols = rows[near_b], cols[near_b]
        coincident = b.near[rows, cols]
        steps = np.zeros(len(rows), dtype=np.int64)
        apart = ~coincident
        steps[apart] = _twins(
            a, b, rows[apart], cols[apart], k_min, k_max, math.cos(parallel_tolerance)
        )
        flagged = steps != 0
        through = b.free[rows, cols] & ~coincident & ~flagged
        n_flag, n_cmp = int(flagged.sum()), int((coincident | through | flagged).sum())
        mask[rows[flagged], cols[flagged]] = True
        offsets.append(steps[flagged] * res)
        per_pair.append((ia, ib, n_flag, n_cmp))
        flagged_n += n_flag
        compared_n += n_cmp
        coincident_n += int(coincident.sum())
        through_n += int(through.sum())
    return OffsetWalls(
        share=flagged_n / compared_n if compared_n else 0.0,
        flagged=flagged_n,
        compared=compared_n,
        coincident=coincident_n,
        seen_through=through_n,
        pairs=len(per_pair),
        flagged_mask=mask,
        offsets=np.concatenate(offsets) if offsets else np.zeros(0),
        per_pair=per_pair,
    )

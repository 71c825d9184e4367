"""Synthetic lidar scans on an occupancy grid for localization tests and benchmarks: the map's
ray cast plus range noise, drop-outs and unmapped discs (the guided person, passers-by), so
they do not depend on the simulator (`sim/`), which is the system-level ground truth."""

from __future__ import annotations

import math

import numpy as np

from domain.occupancy_map import OccupancyGrid

NUM_BEAMS = 360
ANGLE_MIN = -math.pi  # [rad]
ANGLE_INCREMENT = 2 * math.pi / NUM_BEAMS  # [rad]
RANGE_MAX = 12.0  # [m], rplidar-A1-like


def synthetic_scan(
    grid: OccupancyGrid,
    pose: tuple[float, float, float],
    rng: np.random.Generator,
    *,
    noise: float = 0.01,
    dropout: float = 0.05,
    discs: tuple[tuple[float, float, float], ...] = (),
    lidar_offset: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> np.ndarray:
    """Ranges [m] (0 = no return) of a 360-beam scan from the lidar on a robot at `pose`;
    `discs` are unmapped (x, y, radius) circles that occlude the walls, `noise` the range
    standard deviation [m], `dropout` the probability of a missing return."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    lx = pose[0] + c * lidar_offset[0] - s * lidar_offset[1]
    ly = pose[1] + s * lidar_offset[0] + c * lidar_offset[1]
    angles = pose[2] + lidar_offset[2] + ANGLE_MIN + ANGLE_INCREMENT * np.arange(NUM_BEAMS)
    r = grid.ray_cast(lx, ly, angles, RANGE_MAX)
    dx, dy = np.cos(angles), np.sin(angles)
    for cx, cy, radius in discs:
        # Ray-circle intersection: t^2 - 2 t (d . m) + |m|^2 - R^2 = 0, m = centre - origin.
        mx, my = cx - lx, cy - ly
        b = dx * mx + dy * my
        disc = b * b - (mx * mx + my * my - radius * radius)
        with np.errstate(invalid="ignore"):
            t = b - np.sqrt(disc)
        hit = (disc >= 0) & (t > 0)
        r = np.where(hit & (t < r), t, r)
    r = r + rng.normal(0.0, noise, r.size)
    r[rng.random(r.size) < dropout] = 0.0
    r[~np.isfinite(r) | (r >= RANGE_MAX)] = 0.0
    return r

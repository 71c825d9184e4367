"""rplidar-A1-like planar lidar (architecture §5; contract in common notes): 360 beams from
angle -pi counter-clockwise in the body frame, 12 m, range noise growing with range, random
drop-outs, rays cast exactly on the map's wall cells (`domain.ray_casting.WallCaster`), and the
person (a circle) occluding beams. A scan is taken at one
instant (the A1's 0.1 s sweep skew is neglected)."""

from __future__ import annotations

import math

import numpy as np

from domain.occupancy_map import OccupancyGrid
from domain.ray_casting import WallCaster
from sim.config import LidarConfig


def ray_circle(
    ox: float, oy: float, angles: np.ndarray, cx: float, cy: float, r: float
) -> np.ndarray:
    """Distance along each ray from (ox, oy) to a circle, np.inf where it misses."""
    dx, dy = np.cos(angles), np.sin(angles)
    fx, fy = ox - cx, oy - cy
    b = fx * dx + fy * dy
    c = fx * fx + fy * fy - r * r
    disc = b * b - c
    out = np.full(angles.shape, np.inf)
    ok = disc >= 0
    t = -b[ok] - np.sqrt(disc[ok])
    out[ok] = np.where(t >= 0, t, np.inf)
    return out


class Lidar:
    def __init__(self, cfg: LidarConfig, grid: OccupancyGrid) -> None:
        self.cfg = cfg
        self.caster = WallCaster(grid)
        self.increment = 2 * math.pi / cfg.num_beams
        self.body_angles = -math.pi + self.increment * np.arange(cfg.num_beams)

    def scan(
        self,
        pose: tuple[float, float, float],
        person: tuple[float, float, float],
        rng: np.random.Generator | None,
    ) -> np.ndarray:
        """Ranges [m] (0 = no return) from robot `pose` with the person circle (x, y, r);
        `rng` None gives the noiseless geometry."""
        c = self.cfg
        x, y, th = pose
        ox = x + math.cos(th) * c.offset_x - math.sin(th) * c.offset_y
        oy = y + math.sin(th) * c.offset_x + math.cos(th) * c.offset_y
        world = self.body_angles + th
        ranges = self.caster.cast(ox, oy, world, c.range_max)
        ranges = np.minimum(ranges, ray_circle(ox, oy, world, *person))
        if rng is not None:
            ranges = ranges + rng.standard_normal(ranges.shape) * (
                c.range_noise + c.range_noise_per_m * np.where(np.isfinite(ranges), ranges, 0.0)
            )
            ranges[rng.random(ranges.shape) < c.dropout] = np.inf
        ranges[(ranges > c.range_max) | (ranges < c.range_min)] = 0.0
        return ranges

"""Contact of a round body (robot or person) with the map's walls (architecture §5).

A body never passes through a wall: a move that would bring its centre closer to the nearest
occupied cell than its radius is reduced to the axis-aligned part that stays clear (it slides
along the wall), or cancelled. Each new contact is an event with the time and the point where the
body touched the wall; the contact ends once the body is 2 cm clear again.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from domain.occupancy_map import OccupancyGrid

RELEASE_MARGIN = 0.02  # a contact ends when the body is this far clear of the wall [m]


@dataclass(frozen=True)
class Collision:
    who: int  # 0 robot, 1 person
    utime: int  # [us]
    x: float  # contact point on the wall [m]
    y: float  # [m]


class WallDistance:
    """Bilinear interpolation of the map's distance field (cell centres -> any point)."""

    def __init__(self, grid: OccupancyGrid) -> None:
        self.grid = grid
        self.field = np.asarray(grid.distance, dtype=float)
        self.h, self.w = self.field.shape

    def __call__(self, x: float, y: float) -> float:
        g = self.grid
        fx = (x - g.origin[0]) / g.resolution - 0.5
        fy = (y - g.origin[1]) / g.resolution - 0.5
        c0, r0 = math.floor(fx), math.floor(fy)
        if not (0 <= c0 < self.w - 1 and 0 <= r0 < self.h - 1):
            return math.inf  # off the map is not a wall (domain.occupancy_map's convention)
        tx, ty = fx - c0, fy - r0
        f = self.field
        top = f[r0, c0] * (1 - tx) + f[r0, c0 + 1] * tx
        bottom = f[r0 + 1, c0] * (1 - tx) + f[r0 + 1, c0 + 1] * tx
        return float(top * (1 - ty) + bottom * ty)

    def gradient(self, x: float, y: float) -> tuple[float, float]:
        """Unit vector pointing away from the nearest wall."""
        h = self.grid.resolution
        gx = self(x + h, y) - self(x - h, y)
        gy = self(x, y + h) - self(x, y - h)
        n = math.hypot(gx, gy)
        return (gx / n, gy / n) if n > 1e-9 and math.isfinite(n) else (1.0, 0.0)


class Body:
    """Position of a round body that slides along walls and records its collisions."""

    def __init__(self, who: int, x: float, y: float, radius: float, walls: WallDistance) -> None:
        self.who = who
        self.x, self.y = x, y
        self.radius = radius
        self.walls = walls
        self.in_contact = walls(x, y) < radius
        self.collisions: list[Collision] = []

    def _clear(self, x: float, y: float) -> bool:
        return self.walls(x, y) >= self.radius

    def move(self, dx: float, dy: float, utime: int) -> tuple[bool, bool]:
        """Move by (dx, dy) as far as the walls allow; returns whether x and y moved."""
        nx, ny = self.x + dx, self.y + dy
        moved = (True, True)
        if not self._clear(nx, ny):
            if self._clear(nx, self.y):
                ny, moved = self.y, (True, False)
            elif self._clear(self.x, ny):
                nx, moved = self.x, (False, True)
            else:
                nx, ny, moved = self.x, self.y, (False, False)
            if not self.in_contact:
                self.in_contact = True
                gx, gy = self.walls.gradient(self.x + dx, self.y + dy)
                cx, cy = self.x + dx - self.radius * gx, self.y + dy - self.radius * gy
                self.collisions.append(Collision(self.who, utime, cx, cy))
        self.x, self.y = nx, ny
        if self.in_contact and self.walls(nx, ny) > self.radius + RELEASE_MARGIN:
            self.in_contact = False
        return moved

"""Unmapped furniture of person-like size for the depth camera (issue 14): door leaves,
partitions and cabinets, the flat vertical surfaces a person detector must not take for people.

`random_furniture` scatters them in the free space of a map around a point (the guided person),
clear of the bodies given, so that they stand in the camera's view beside the person. Sizes are
those of real rooms: doors 0.8-1.0 m wide and 2.0 m high, partitions 0.6-1.2 m wide and 1.2-1.8
m high, cabinets 0.4-1.0 m wide, 0.3-0.6 m deep and 0.7-2.0 m high.
"""

from __future__ import annotations

import math

import numpy as np

from domain.occupancy_map import OccupancyGrid
from sim.camera import Panel, box_panels

KINDS = ("door", "partition", "cabinet")


def furniture_piece(kind: str, x: float, y: float, yaw: float, rng: np.random.Generator):
    """The panels of one piece centred at (x, y), its long side along `yaw`, and its footprint
    radius [m]."""
    if kind == "cabinet":
        length, depth = rng.uniform(0.4, 1.0), rng.uniform(0.3, 0.6)
        panels = box_panels(x, y, length, depth, yaw, rng.uniform(0.7, 2.0))
        return panels, 0.5 * math.hypot(length, depth)
    if kind == "door":
        length, height = rng.uniform(0.8, 1.0), 2.0
    elif kind == "partition":
        length, height = rng.uniform(0.6, 1.2), rng.uniform(1.2, 1.8)
    else:
        raise ValueError(f"unknown furniture kind {kind!r}")
    # A leaf 4 cm thick: a thin box, so it is seen from either side and edge-on.
    return box_panels(x, y, length, 0.04, yaw, height), 0.5 * length


def random_furniture(
    grid: OccupancyGrid,
    rng: np.random.Generator,
    around: tuple[float, float],
    clear_of: list[tuple[float, float, float]],
    count: int,
    *,
    spread: tuple[float, float] = (0.6, 2.0),
    attempts: int = 200,
) -> tuple[Panel, ...]:
    """Up to `count` pieces at `spread` metres from `around`, each inside the map's free space
    and 0.1 m clear of every (x, y, radius) in `clear_of` and of the pieces placed before."""
    placed: list[tuple[float, float, float]] = list(clear_of)
    panels: list[Panel] = []
    for _ in range(attempts):
        if len(placed) - len(clear_of) >= count:
            break
        kind = KINDS[int(rng.integers(len(KINDS)))]
        r = rng.uniform(*spread)
        a = rng.uniform(-math.pi, math.pi)
        x, y = around[0] + r * math.cos(a), around[1] + r * math.sin(a)
        piece, radius = furniture_piece(kind, x, y, rng.uniform(-math.pi, math.pi), rng)
        if any(math.hypot(x - bx, y - by) < radius + br + 0.1 for bx, by, br in placed):
            continue
        corners = np.array([(p.x0, p.y0) for p in piece])
        if (grid.distance_at(corners[:, 0], corners[:, 1], blocked=True) <= 0.0).any():
            continue  # inside or through a wall
        placed.append((x, y, radius))
        panels.extend(piece)
    return tuple(panels)

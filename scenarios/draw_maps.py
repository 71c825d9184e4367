"""Draws the bundled maps from free-space rectangles and writes them as map_server maps
(plain-text P2 PGM + YAML), so their geometry is readable and reviewable here.

Run `python -m scenarios.draw_maps` after editing a layout; `tests/test_scenarios.py` checks the
committed maps still equal what this file draws.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from core.occupancy_map import OccupancyGrid

RESOLUTION = 0.05  # [m/cell]
HERE = Path(__file__).parent

# (x_min, x_max, y_min, y_max) of free space [m]; everything else is wall.
LAYOUTS: dict[str, tuple[tuple[float, float], list[tuple[float, float, float, float]]]] = {
    # The paper's Fig. 7, reconstructed: a room, a 1.5 m doorway, a 1.8 m corridor, then a
    # 1.0 m doorway in the corridor's side wall, right at a corner: a taut 1.6 m pair is pulled
    # into the jamb (the person cuts the corner); with a slack leash the robot can reposition
    # in the doorway first and then pull the person straight through.
    "paper_doorway": (
        (20.0, 10.0),
        [
            (0.2, 7.8, 0.2, 9.8),  # start room
            (7.8, 8.0, 3.95, 5.45),  # first doorway, 1.5 m
            (8.0, 15.6, 3.8, 5.6),  # corridor, 1.8 m
            (13.8, 14.8, 5.6, 5.8),  # second doorway, 1.0 m
            (13.8, 14.8, 5.8, 7.0),  # narrow passage behind it, 1.0 m
            (12.0, 19.8, 7.0, 9.8),  # goal room
        ],
    ),
    "open_room": ((10.0, 8.0), [(0.2, 9.8, 0.2, 7.8)]),
    "straight_corridor": ((16.0, 4.0), [(0.2, 15.8, 1.0, 3.0)]),
}


def draw(
    size: tuple[float, float], free: list[tuple[float, float, float, float]], name: str
) -> OccupancyGrid:
    width, height = round(size[0] / RESOLUTION), round(size[1] / RESOLUTION)
    occupied = np.ones((height, width), dtype=bool)
    for x0, x1, y0, y1 in free:
        occupied[
            round(y0 / RESOLUTION) : round(y1 / RESOLUTION),
            round(x0 / RESOLUTION) : round(x1 / RESOLUTION),
        ] = False
    return OccupancyGrid(occupied, RESOLUTION, (0.0, 0.0), name=name)


def main() -> None:
    for name, (size, free) in LAYOUTS.items():
        path = draw(size, free, name).save(HERE / name / "map.yaml", ascii_pgm=True)
        print(f"wrote {path}")


if __name__ == "__main__":
    main()

"""Draws the bundled synthetic maps from free-space rectangles (and furniture rectangles put back
into them) and writes them as map_server maps (plain-text P2 PGM + YAML), so their geometry is
readable and reviewable here. The real-building maps (`real_*`) are built from recorded lidar
logs instead; each one's scenario.yaml names the command.

Run `python -m scenarios.draw_maps` after editing a layout; `tests/test_scenarios.py` checks the
committed maps still equal what this file draws.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from domain.occupancy_map import OccupancyGrid

RESOLUTION = 0.05  # [m/cell]
HERE = Path(__file__).parent

Rect = tuple[float, float, float, float]  # (x_min, x_max, y_min, y_max) [m]


@dataclass(frozen=True)
class Layout:
    """A map of `size` (width, height) [m]: wall everywhere except the `free` rectangles, then
    the `blocked` rectangles (furniture) are wall again."""

    size: tuple[float, float]
    free: tuple[Rect, ...]
    blocked: tuple[Rect, ...] = ()

    def mirrored_y(self) -> Layout:
        """The same layout upside down (a left turn becomes a right turn)."""
        h = self.size[1]
        flip = lambda r: (r[0], r[1], h - r[3], h - r[2])  # noqa: E731
        return Layout(self.size, tuple(map(flip, self.free)), tuple(map(flip, self.blocked)))


def straight_door(width: float) -> Layout:
    """Two 6.6 m x 7.6 m rooms; a door of `width` in the 0.2 m wall between them, centred on
    y = 4, the line from start to goal."""
    return Layout(
        (14.0, 8.0),
        (
            (0.2, 6.8, 0.2, 7.8),  # start room
            (6.8, 7.0, 4.0 - width / 2, 4.0 + width / 2),  # the door
            (7.0, 13.8, 0.2, 7.8),  # goal room
        ),
    )


# A corridor ending in a 0.9 m door in its left side wall, like the paper's Fig. 7 but with a
# narrower corridor (1.6 m) and door, and the goal room directly behind the door.
CORNER_LEFT = Layout(
    (16.0, 10.0),
    (
        (0.2, 5.0, 0.2, 6.0),  # start room
        (5.0, 5.2, 2.25, 3.75),  # 1.5 m doorway
        (5.2, 12.0, 2.2, 3.8),  # corridor, 1.6 m
        (11.1, 12.0, 3.8, 4.0),  # side door, 0.9 m, flush with the corridor's end
        (8.0, 15.8, 4.0, 9.8),  # goal room
    ),
)

LAYOUTS: dict[str, Layout] = {
    # The paper's Fig. 7, reconstructed: a room, a 1.5 m doorway, a 1.8 m corridor, then a
    # 1.0 m doorway in the corridor's side wall, right at a corner: a taut 1.6 m pair is pulled
    # into the jamb (the person cuts the corner); with a slack leash the robot can reposition
    # in the doorway first and then pull the person straight through.
    "paper_doorway": Layout(
        (20.0, 10.0),
        (
            (0.2, 7.8, 0.2, 9.8),  # start room
            (7.8, 8.0, 3.95, 5.45),  # first doorway, 1.5 m
            (8.0, 15.6, 3.8, 5.6),  # corridor, 1.8 m
            (13.8, 14.8, 5.6, 5.8),  # second doorway, 1.0 m
            (13.8, 14.8, 5.8, 7.0),  # narrow passage behind it, 1.0 m
            (12.0, 19.8, 7.0, 9.8),  # goal room
        ),
    ),
    "open_room": Layout((10.0, 8.0), ((0.2, 9.8, 0.2, 7.8),)),
    "straight_corridor": Layout((16.0, 4.0), ((0.2, 15.8, 1.0, 3.0),)),
    "door_straight_080": straight_door(0.8),
    "door_straight_090": straight_door(0.9),
    "door_straight_100": straight_door(1.0),
    "door_straight_120": straight_door(1.2),
    "corner_door_left": CORNER_LEFT,
    "corner_door_right": CORNER_LEFT.mirrored_y(),
    # Two 1.0 m doors offset across a 2.4 m deep middle room: up, through, down, through.
    "s_bend": Layout(
        (14.0, 8.0),
        (
            (0.2, 4.8, 0.2, 7.8),  # start room
            (4.8, 5.0, 5.8, 6.8),  # upper door
            (5.0, 7.4, 0.2, 7.8),  # middle room, 2.4 m deep
            (7.4, 7.6, 1.2, 2.2),  # lower door
            (7.6, 13.8, 0.2, 7.8),  # goal room
        ),
    ),
    # A 11.6 m x 7.6 m room with two rows of shelves and tables across the way, gaps of
    # 1.1-1.4 m between them; the direct line y = 4 passes a 1.2 m gap in the second row only.
    "furnished_room": Layout(
        (12.0, 8.0),
        ((0.2, 11.8, 0.2, 7.8),),
        (
            (3.5, 4.3, 0.2, 1.9),  # shelf on the lower wall
            (3.5, 4.3, 3.2, 4.8),  # table on the direct line; gaps 1.3 m either side
            (3.5, 4.3, 6.1, 7.8),  # shelf on the upper wall
            (6.5, 7.7, 0.2, 1.2),  # shelf
            (6.5, 7.7, 2.4, 3.4),  # table; gap 1.2 m below
            (6.5, 7.7, 4.6, 5.6),  # table; the direct gap 3.4-4.6 (1.2 m)
            (6.5, 7.7, 7.0, 7.8),  # shelf; gap 1.4 m below
            (9.2, 9.8, 6.0, 7.8),  # cabinet near the goal
        ),
    ),
    # The corridor on the line to the goal ends blind 0.2 m short of the goal room; the way in
    # is the upper corridor.
    "dead_end": Layout(
        (16.0, 10.0),
        (
            (0.2, 4.8, 0.2, 9.8),  # start room
            (4.8, 11.0, 3.2, 4.8),  # corridor to the dead end, 1.6 m
            (4.8, 11.2, 8.0, 9.6),  # the way round, 1.6 m
            (11.2, 15.8, 0.2, 9.8),  # goal room
        ),
    ),
    "facing_away": Layout((10.0, 6.0), ((0.2, 9.8, 0.2, 5.8),)),
    # A 1.6 m corridor with a 1.0 m door half-way along its upper wall into a room.
    "side_door_corridor": Layout(
        (16.0, 8.0),
        (
            (0.2, 15.8, 1.0, 2.6),  # corridor, 1.6 m
            (7.5, 8.5, 2.6, 2.8),  # side door, 1.0 m
            (5.0, 11.0, 2.8, 7.8),  # room
        ),
    ),
    # 40 m of 1.8 m corridors: east, a T junction (the branch east is a dead end), north,
    # a 90 degree turn east, then a 1.0 m door into the goal room; side rooms on the way.
    "long_corridor": Layout(
        (30.0, 20.0),
        (
            (0.2, 26.0, 1.0, 2.8),  # corridor 1 (east), past the junction to a dead end
            (18.2, 20.0, 2.8, 14.0),  # corridor 2 (north)
            (20.0, 29.8, 12.2, 14.0),  # corridor 3 (east)
            (3.0, 7.0, 3.0, 8.0),  # side room 1
            (4.5, 5.5, 2.8, 3.0),  # its door, 1.0 m
            (9.0, 13.0, 3.0, 8.0),  # side room 2
            (10.5, 11.5, 2.8, 3.0),  # its door, 1.0 m
            (13.5, 18.0, 6.0, 10.0),  # side room 3, west of corridor 2
            (18.0, 18.2, 7.5, 8.5),  # its door, 1.0 m
            (22.0, 28.0, 14.2, 19.8),  # goal room
            (24.5, 25.5, 14.0, 14.2),  # its door, 1.0 m
        ),
    ),
    # A room and a 1.2 m door above the start's line; the person starts beside the robot.
    "person_off_axis": Layout(
        (12.0, 8.0),
        (
            (0.2, 6.8, 0.2, 7.8),  # start room
            (6.8, 7.0, 5.4, 6.6),  # door, 1.2 m
            (7.0, 11.8, 0.2, 7.8),  # goal room
        ),
    ),
    # Rooms inside 1.2 m thick walls, so that a robot goal beyond a wall is in the wall, on the map.
    "goal_heading_into_wall": Layout((11.0, 7.0), ((0.2, 9.8, 0.2, 5.8),)),
    "goal_by_wall_any_heading": Layout((11.0, 7.0), ((0.2, 9.8, 0.2, 5.8),)),
}


def draw(
    size: tuple[float, float],
    free: tuple[Rect, ...] | list[Rect],
    name: str,
    blocked: tuple[Rect, ...] | list[Rect] = (),
) -> OccupancyGrid:
    width, height = round(size[0] / RESOLUTION), round(size[1] / RESOLUTION)
    occupied = np.ones((height, width), dtype=bool)
    for rects, value in ((free, False), (blocked, True)):
        for x0, x1, y0, y1 in rects:
            occupied[
                round(y0 / RESOLUTION) : round(y1 / RESOLUTION),
                round(x0 / RESOLUTION) : round(x1 / RESOLUTION),
            ] = value
    return OccupancyGrid(occupied, RESOLUTION, (0.0, 0.0), name=name)


def draw_layout(name: str) -> OccupancyGrid:
    layout = LAYOUTS[name]
    return draw(layout.size, layout.free, name, layout.blocked)


def main() -> None:
    for name in LAYOUTS:
        path = draw_layout(name).save(HERE / name / "map.yaml", ascii_pgm=True)
        print(f"wrote {path}")


if __name__ == "__main__":
    main()

"""The scenario suite on disk: which folders hold a scenario, and whether a scenario's start is
one the pair can actually stand in (robot and person clear of the walls, the leash between them
not through a wall). Used by the suite benchmark and the tests, for bundled and users' folders."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from core.occupancy_map import OccupancyGrid
from core.scenario import Scenario

SCENARIO_FILE = "scenario.yaml"
BUNDLED = Path(__file__).parent  # the scenarios shipped with the stack
LEASH_SAMPLES = 25  # points checked along the start's leash [-]


class CatalogError(ValueError):
    """A scenarios folder that does not exist or holds no scenario, or an unknown name."""


def find(folder: str | Path) -> dict[str, Path]:
    """name -> scenario.yaml of every immediate sub-folder of `folder` that holds one, sorted."""
    folder = Path(folder)
    if not folder.is_dir():
        raise CatalogError(f"{folder}: no such folder")
    found = {p.parent.name: p for p in sorted(folder.glob(f"*/{SCENARIO_FILE}"))}
    if not found:
        raise CatalogError(f"{folder}: no sub-folder holds a {SCENARIO_FILE}")
    return found


def select(found: dict[str, Path], names: list[str] | None) -> dict[str, Path]:
    """The named scenarios (all when `names` is empty), in the order given."""
    if not names:
        return found
    unknown = [n for n in names if n not in found]
    if unknown:
        raise CatalogError(f"no scenario named {', '.join(unknown)}; known: {', '.join(found)}")
    return {n: found[n] for n in dict.fromkeys(names)}


def start_problems(scenario: Scenario, grid: OccupancyGrid | None = None) -> list[str]:
    """What is wrong with the start (empty when the robot, the person and the leash between them
    are all clear of walls and on the map)."""
    grid = grid or OccupancyGrid.load(scenario.map_path)
    m = scenario.model
    q = scenario.initial_q()
    px, py = scenario.person_start_xy()
    out = []
    x0, x1, y0, y1 = grid.extent
    for who, (x, y), radius in (("robot", (q[0], q[1]), m.robot_radius),
                                ("person", (px, py), m.person_radius)):  # fmt: skip
        if not (x0 <= x <= x1 and y0 <= y <= y1):
            out.append(f"{who} starts off the map at ({x:.2f}, {y:.2f})")
        elif (d := float(grid.distance_at(x, y, blocked=True))) <= radius:
            out.append(f"{who} at ({x:.2f}, {y:.2f}) is {d:.2f} m from a wall, radius {radius}")
    s = np.linspace(0.0, 1.0, LEASH_SAMPLES)
    lx, ly = px + s * (q[0] - px), py + s * (q[1] - py)
    if grid.is_occupied(lx, ly).any():
        out.append("the leash from person to robot crosses a wall")
    return out

"""Routes drawn at random on a building map, as scenario folders for `bench.scenarios`: so that
the guide is measured on routes nobody chose for it, on any building (your own map from
`apps.build_map` too).

Each route is a goal and a start the person can walk between, `--min-m` to `--max-m` apart
along the person's shortest walk (`planning.person_reach` on the map inflated by the person's
radius and the planner's margin), both at least `--clearance` from walls, so that the pair has
room to stand there. The robot starts l0 ahead of the person, `--clearance` from walls too,
facing the first step of that walk (the nearest heading where it fits); the goal leaves the
heading free. The draw comes from `--seed` only: the same map and seed give the same routes.

    python -m scenarios.random_routes MAP.yaml --out DIR [--count N] [--min-m M] [--max-m M]
        [--clearance M] [--seed S]
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import yaml

from domain.config import ConfigError
from domain.model import ModelParams
from domain.occupancy_map import OccupancyGrid
from domain.scenario import Goal, PersonStart, Pose2, Scenario
from planning.footprint import Footprint
from planning.global_planner import GlobalPlannerConfig
from planning.person_reach import PersonReach
from runtime.cli import UserError, parser, run_main

HEADINGS = 24  # start headings tried, from the walk's first step outwards [-]
STEP_M = 0.5  # the first step of the walk is judged this far out [m]
GOAL_TRIES = 200  # goals drawn before giving up on a route [-]
TOLERANCE_M = 0.5  # the goal's tolerance [m]


def route_timeout(walk_m: float, speed: float) -> float:
    """A generous limit: four times the walk at the comfortable speed, plus a minute [s]."""
    return round(60.0 + 4.0 * walk_m / speed)


def start_heading(reach: PersonReach, px: float, py: float) -> list[float]:
    """Headings [rad] from the person at (px, py), the walk's first step first: by how little
    the person's remaining walk is after STEP_M that way."""
    angles = np.linspace(-math.pi, math.pi, HEADINGS, endpoint=False)
    left = [reach.distance(px + STEP_M * math.cos(a), py + STEP_M * math.sin(a)) for a in angles]
    return [float(angles[i]) for i in np.argsort(left, kind="stable")]


def narrowest_passage(grid: OccupancyGrid, reach: PersonReach, px: float, py: float) -> float:
    """Twice the least wall clearance on the person's shortest walk from (px, py) to the goal,
    followed down the walk's distance field cell by cell [m]: how narrow the way gets."""
    dist = reach.distance_grid
    cell = reach.cell(px, py)
    assert cell is not None
    row, col = cell
    least = math.inf
    while True:
        least = min(least, float(grid.distance_at(*reach.cell_center(row, col), blocked=True)))
        window = dist[max(row - 1, 0) : row + 2, max(col - 1, 0) : col + 2]
        r, c = np.unravel_index(int(np.argmin(window)), window.shape)
        r, c = r + max(row - 1, 0), c + max(col - 1, 0)
        if dist[r, c] >= dist[row, col]:
            return 2.0 * least
        row, col = int(r), int(c)


def scenario_dict(name, map_ref, robot, goal, timeout) -> dict:
    return {
        "name": name,
        "map": map_ref,
        "start": {"x": robot[0], "y": robot[1], "theta": robot[2]},
        "person": {"phi": 0.0},
        "goal": {"x": goal[0], "y": goal[1], "tolerance": TOLERANCE_M},
        "timeout_s": timeout,
        "seed": 0,
    }


def draw_routes(
    map_path: Path,
    out: Path,
    count: int,
    min_m: float,
    max_m: float,
    clearance: float,
    seed: int,
) -> list[Path]:
    """Write `count` route scenarios under `out`; returns their scenario.yaml paths."""
    grid = OccupancyGrid.load(map_path)
    params, cfg = ModelParams(), GlobalPlannerConfig()
    fp = Footprint(grid, params, cfg.margin, cfg.leash_clearance)
    rng = np.random.default_rng(seed)
    roomy = np.argwhere(grid.blocked_distance >= clearance)
    if len(roomy) == 0:
        raise UserError(f"{map_path}: no place {clearance} m clear of walls")
    out.mkdir(parents=True, exist_ok=True)
    map_ref = os.path.relpath(map_path.resolve(), out.resolve() / "x")
    # The building's name: the map file's, or its folder's for a map.yaml.
    building = map_path.resolve().parent.name if map_path.stem == "map" else map_path.stem
    written: list[Path] = []
    for n in range(count):
        for _ in range(GOAL_TRIES):
            route = _draw_one(grid, fp, params, rng, roomy, min_m, max_m, clearance)
            if route is not None:
                break
        else:
            raise UserError(
                f"{map_path}: no route of {min_m}-{max_m} m between places {clearance} m clear "
                f"found in {GOAL_TRIES} tries"
            )
        robot, goal, walk, narrowest = route
        name = f"{building}_route_{n:02d}"
        note = (
            f"# Tests: a route drawn at random on {building} (seed {seed}): the person walks "
            f"{walk:.1f} m from ({robot[3]:.2f}, {robot[4]:.2f}) to ({goal[0]:.2f}, "
            f"{goal[1]:.2f}); the narrowest passage on the way is {narrowest:.2f} m.\n"
            f"# Made by: python -m scenarios.random_routes {map_path} --out {out} --count {count} "
            f"--min-m {min_m} --max-m {max_m} --clearance {clearance} --seed {seed}\n"
        )
        body = scenario_dict(
            name, map_ref, robot[:3], goal, route_timeout(walk, cfg.comfortable_speed)
        )
        path = out / name / "scenario.yaml"
        path.parent.mkdir(exist_ok=True)
        path.write_text(note + yaml.safe_dump(body, sort_keys=False))
        written.append(path)
    return written


def _draw_one(grid, fp, params, rng, roomy, min_m, max_m, clearance):
    """(robot pose + person position, goal, walk length, narrowest passage) of one route, or
    None."""
    row, col = roomy[rng.integers(len(roomy))]
    goal = tuple(round(float(v), 2) for v in grid.cell_center(int(row), int(col)))
    reach = PersonReach(grid, fp.person_grid, fp.person_threshold, goal, 0.1)
    # Starts: the walk's coarse cells at the asked distance whose centre is roomy.
    rows, cols = np.indices(reach.distance_grid.shape)
    cx, cy = reach.cell_center(rows, cols)
    to_goal = reach.distance_grid
    roomy_start = grid.distance_at(cx, cy, blocked=True) >= clearance
    ok = (to_goal >= min_m) & (to_goal <= max_m) & roomy_start
    starts = np.argwhere(ok)
    if len(starts) == 0:
        return None
    row, col = starts[rng.integers(len(starts))]
    px, py = (round(float(v), 2) for v in reach.cell_center(int(row), int(col)))
    l0 = params.leash_length
    for heading in start_heading(reach, px, py):
        robot = (round(px + l0 * math.cos(heading), 3), round(py + l0 * math.sin(heading), 3))
        if grid.distance_at(*robot, blocked=True) < clearance:
            continue  # the robot needs the room too: not in a doorway
        trial = _scenario_at(robot, heading, goal)
        if not trial.start_problems(grid):
            walk = float(reach.distance(px, py))
            return (
                (*robot, round(heading, 4), px, py),
                goal,
                walk,
                narrowest_passage(grid, reach, px, py),
            )
    return None


def _scenario_at(robot, heading, goal) -> Scenario:
    """A scenario for the start checks only (its map is not read)."""
    start, person = Pose2(robot[0], robot[1], heading), PersonStart()
    target = Goal(goal[0], goal[1], None, TOLERANCE_M)
    return Scenario(Path("route"), "route", Path("."), start, person, target, 60.0, 0,
                    ModelParams(), {})  # fmt: skip


def main(argv: Sequence[str] | None = None) -> int:
    ap = parser("scenarios.random_routes", __doc__.splitlines()[0])
    ap.add_argument("map", type=Path, help="map_server YAML of the building")
    ap.add_argument("--out", type=Path, required=True, help="folder to write route_NN/ into")
    ap.add_argument("--count", type=int, default=10, help="routes [10]")
    ap.add_argument("--min-m", type=float, default=10.0, help="shortest walk [m, 10]")
    ap.add_argument("--max-m", type=float, default=30.0, help="longest walk [m, 30]")
    ap.add_argument("--clearance", type=float, default=0.6, help="start, goal from walls [m]")
    ap.add_argument("--seed", type=int, default=0, help="the draw's seed [0]")
    args = ap.parse_args(argv)
    if not args.map.is_file():
        raise UserError(f"{args.map}: no such file")
    if args.count < 1 or not 0.0 < args.min_m <= args.max_m or args.clearance <= 0.0:
        raise UserError("need --count >= 1, 0 < --min-m <= --max-m and --clearance > 0")
    try:
        paths = draw_routes(
            args.map, args.out, args.count, args.min_m, args.max_m, args.clearance, args.seed
        )
        for p in paths:
            Scenario.load(p)  # each one loads as the suite will load it
    except (ConfigError, ValueError, OSError) as exc:
        raise UserError(str(exc)) from None
    print(f"wrote {len(paths)} routes under {args.out}: python -m bench.scenarios "
          f"--scenarios-dir {args.out}")  # fmt: skip
    return 0


if __name__ == "__main__":
    run_main(main)

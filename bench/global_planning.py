"""Global planning benchmark (issue 10): per scenario, the lattice search (the default), the
paper's A* and OMPL RRT-Connect side by side: success, plan time p50/p95, and the cost (the
pair's time to goal, scored the same way for every planner) against the best cost found by
long optimizing runs (the lattice at weight 1 on a finer lattice, and OMPL BIT*, each
`--reference-s` long). Optionally a real building map (`--building`, e.g. the Intel map from
`apps.build_map`), as is and embedded in a `--pad` x `--pad` m map, for the plan time there.
Targets: cost within 10 % of the reference; p95 <= 100 ms (aim 50 ms) on rooms up to 20 x 20 m.

    python -m bench.global_planning [--scenarios DIR] [--repeats N] [--reference-s S]
        [--building MAP.yaml --building-scenario NAME] [--pad M]
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from bench.common import print_table, stats_ms, write_json
from domain.config import load_yaml
from domain.occupancy_map import OccupancyGrid
from domain.scenario import Scenario
from perception.config import PerceptionConfig
from planning.astar_baseline import astar_baseline
from planning.footprint import Footprint
from planning.global_planner import GlobalPath, GlobalPlannerConfig, PersonGoal, plan_global
from planning.person_reach import PersonReach
from runtime.cli import ProgressLine, parser, run_main

ROOT = Path(__file__).resolve().parents[1]
ROOM_SIZE = 20.0  # the p95 target holds for maps up to this size [m]
FAR_CLEARANCE = 0.6  # the building's farthest goal keeps this far from walls [m]
# The reference: the lattice at weight 1 on twice the headings and half the cells, and BIT*.
REFERENCE_LATTICE = {"heuristic_weight": 1.0, "heading_bins": 72, "cell_size": 0.1}


@dataclasses.dataclass
class Query:
    name: str
    grid: OccupancyGrid
    q0: np.ndarray
    goal: PersonGoal
    scenario: Scenario

    @property
    def leash_stiffness(self) -> float:
        """Perception's identified leash-and-arm stiffness, as the planning node plans with."""
        return self.scenario.section("perception", PerceptionConfig).tracking.leash_stiffness

    @property
    def size(self) -> float:
        x0, x1, y0, y1 = self.grid.extent
        return max(x1 - x0, y1 - y0)


def scenario_queries(folder: Path) -> list[Query]:
    """Every scenario under `folder`; a goal without `theta` leaves the heading free."""
    out = []
    for path in sorted(folder.glob("*/scenario.yaml")):
        s = Scenario.load(path)
        theta = load_yaml(path)["goal"].get("theta")
        goal = PersonGoal(s.goal.x, s.goal.y, s.goal.tolerance, theta)
        out.append(Query(s.name, OccupancyGrid.load(s.map_path), s.initial_q(), goal, s))
    return out


def padded(grid: OccupancyGrid, size: float) -> OccupancyGrid:
    """`grid` in the middle of a size x size m map of unknown cells."""
    n = round(size / grid.resolution)
    h, w = grid.height, grid.width
    if n < max(h, w):
        return grid
    r0, c0 = (n - h) // 2, (n - w) // 2
    occ = np.zeros((n, n), dtype=bool)
    unknown = np.ones((n, n), dtype=bool)
    occ[r0 : r0 + h, c0 : c0 + w] = grid.occupied
    unknown[r0 : r0 + h, c0 : c0 + w] = grid.unknown
    origin = (grid.origin[0] - c0 * grid.resolution, grid.origin[1] - r0 * grid.resolution)
    return OccupancyGrid(occ, grid.resolution, origin, unknown, f"{grid.name}_{size:.0f}m")


def building_queries(map_path: Path, base: Query, pad: float) -> list[Query]:
    """The scenario's start and goal on the whole building map, and from the same start to the
    farthest place the person can walk to that leaves the pair room (FAR_CLEARANCE from walls);
    both again on the map padded to pad x pad m."""
    grid = OccupancyGrid.load(map_path)
    m, cfg = base.scenario.model, GlobalPlannerConfig(planner="lattice")
    fp = Footprint(grid, m, cfg.margin, cfg.leash_clearance)
    px, py = base.scenario.person_start_xy()
    wave = PersonReach(grid, fp.person_grid, fp.person_threshold, (px, py), 0.1)
    rows, cols = np.indices(wave.distance_grid.shape)
    cx, cy = wave.cell_center(rows, cols)
    roomy = grid.distance_at(cx, cy, blocked=True) >= FAR_CLEARANCE
    reachable = np.isfinite(wave.distance_grid) & roomy
    dist = np.where(reachable, wave.distance_grid, -1.0)
    row, col = np.unravel_index(int(np.argmax(dist)), dist.shape)
    far = wave.cell_center(int(row), int(col))
    far_goal = PersonGoal(round(far[0], 2), round(far[1], 2), base.goal.tolerance, None)
    out = []
    for g in (grid, padded(grid, pad)):
        tag = f"{g.width * g.resolution:.0f} m"
        out.append(Query(f"building {tag}: {base.name}", g, base.q0, base.goal, base.scenario))
        if reachable.any():
            out.append(Query(f"building {tag}: farthest", g, base.q0, far_goal, base.scenario))
    return out


def timed(
    planner: Callable[..., GlobalPath], q: Query, configs: list[GlobalPlannerConfig], realtime
) -> tuple[list[GlobalPath], dict]:
    kw = {"realtime": realtime}
    if planner is plan_global:  # the paper's A* has no person stretch
        kw["leash_stiffness"] = q.leash_stiffness
    paths = [planner(q.grid, q.q0, q.goal, q.scenario.model, c, **kw) for c in configs]
    ok = [p for p in paths if p.ok]
    times = stats_ms([p.plan_time_ms * 1e-3 for p in paths])
    best = min(ok, key=lambda p: p.cost) if ok else None
    row = {
        "planner": paths[0].planner,
        "success": f"{len(ok)}/{len(paths)}",
        "time_p50_ms": times["p50_ms"],
        "time_p95_ms": times["p95_ms"],
        "cost_s": float(np.median([p.cost for p in ok])) if ok else math.inf,
        "slack_share": float(np.mean(best.modes == 0)) if best else math.nan,
        "note": (best.note if best else next((p.reason for p in paths if not p.ok), ""))[:70],
    }
    return paths, row


def main(argv: Sequence[str] | None) -> int:
    ap = parser("bench.global_planning", __doc__.splitlines()[0])
    ap.add_argument("--scenarios", type=Path, default=ROOT / "scenarios", help="scenario folders")
    ap.add_argument("--repeats", type=int, default=5, help="timed runs per query and planner")
    ap.add_argument("--reference-s", type=float, default=10.0, help="each reference run [s]")
    ap.add_argument("--building", type=Path, help="a building map.yaml (apps.build_map)")
    ap.add_argument("--building-scenario", default="real_intel", help="its start and goal")
    ap.add_argument("--pad", type=float, default=60.0, help="also plan on it padded to M x M m")
    ap.add_argument("--only", nargs="*", default=[], help="query names to run")
    args = ap.parse_args(argv)
    if args.repeats < 1 or args.reference_s <= 0:
        ap.error("--repeats and --reference-s must be positive")
    queries = scenario_queries(args.scenarios)
    if args.building:
        base = next((q for q in queries if q.name == args.building_scenario), None)
        if base is None:
            ap.error(f"--building-scenario {args.building_scenario}: no such scenario")
        queries += building_queries(args.building, base, args.pad)
    if args.only:
        queries = [q for q in queries if q.name in args.only]
    base = GlobalPlannerConfig(planner="lattice")
    ompl = dataclasses.replace(base, planner="rrtconnect")
    astar = dataclasses.replace(base, max_expansions=10**6, time_limit=5.0)
    reference = [
        dataclasses.replace(
            base, **REFERENCE_LATTICE, max_expansions=10**7, time_limit=args.reference_s
        ),
        dataclasses.replace(base, planner="bitstar", time_limit=args.reference_s),
    ]
    rows: list[dict] = []
    summary: dict = {
        "lattice_room_times_ms": [],
        "lattice_room_solved_ms": [],
        "lattice_cost_ratio": {},
    }
    progress = ProgressLine("bench.global_planning", "queries")
    for i, q in enumerate(queries):
        progress(i, len(queries), q.name)
        entries = []
        paths, row = timed(plan_global, q, [base] * args.repeats, False)
        entries.append(("lattice", paths, row))
        entries.append(("paper A*", *timed(astar_baseline, q, [astar], True)))
        seeds = [dataclasses.replace(ompl, seed=i + 1) for i in range(args.repeats)]
        entries.append(("ompl", *timed(plan_global, q, seeds, True)))
        m = q.scenario.model
        k = q.leash_stiffness
        refs = [
            plan_global(q.grid, q.q0, q.goal, m, c, realtime=True, leash_stiffness=k)
            for c in reference
        ]
        # The paper's A* stops with the robot within half a lattice step of its goal, short of
        # it or beyond: its cost is not the same task's, so it does not enter the reference.
        found = [p for label, ps, _ in entries if label != "paper A*" for p in ps]
        ref = min((p.cost for p in refs + found if p.ok), default=math.inf)
        for label, paths, row in entries:
            row.update(query=q.name, size_m=round(q.size, 1), reference_s=ref)
            row["cost_ratio"] = row["cost_s"] / ref if math.isfinite(ref) else math.nan
            rows.append(row)
            if label == "lattice":
                summary["lattice_cost_ratio"][q.name] = row["cost_ratio"]
                if q.size <= ROOM_SIZE:
                    summary["lattice_room_times_ms"] += [p.plan_time_ms for p in paths]
                    summary["lattice_room_solved_ms"] += [p.plan_time_ms for p in paths if p.ok]
    progress(len(queries), len(queries))
    columns = [
        "query",
        "size_m",
        "planner",
        "success",
        "time_p50_ms",
        "time_p95_ms",
        "cost_s",
        "reference_s",
        "cost_ratio",
        "slack_share",
        "note",
    ]
    print_table("Global planning: lattice vs the paper's A* vs OMPL RRT-Connect", rows, columns)
    room, solved = summary["lattice_room_times_ms"], summary["lattice_room_solved_ms"]
    finite = {n: r for n, r in summary["lattice_cost_ratio"].items() if math.isfinite(r)}
    ratios = list(finite.values())
    if room:
        summary["lattice_room_p50_ms"] = float(np.percentile(room, 50))
        summary["lattice_room_p95_ms"] = float(np.percentile(room, 95))
        print(
            f"\nlattice on maps <= {ROOM_SIZE:.0f} m: p50 {summary['lattice_room_p50_ms']:.1f} ms,"
            f" p95 {summary['lattice_room_p95_ms']:.1f} ms (target p95 <= 100 ms, aim 50 ms)"
        )
    if solved:
        # Searches that end without a path (exhausted, or at their budget) run longest: the
        # figure above counts them, this one the searches that found a route.
        summary["lattice_room_solved_p95_ms"] = float(np.percentile(solved, 95))
        print(
            f"  of the {len(solved)} of {len(room)} that found a route: p95 "
            f"{summary['lattice_room_solved_p95_ms']:.1f} ms"
        )
    if ratios:
        worst = max(finite, key=lambda n: finite[n])  # among the queries the lattice solved
        summary["lattice_cost_ratio_max"] = max(ratios)
        print(
            f"lattice cost / reference: max {max(ratios):.3f} ({worst}), "
            f"median {float(np.median(ratios)):.3f} (target <= 1.10)"
        )
    write_json(
        "global_planning",
        {
            "repeats": args.repeats,
            "reference_s": args.reference_s,
            "config": dataclasses.asdict(base),
            "reference_configs": [dataclasses.asdict(c) for c in reference],
            "rows": rows,
            "summary": summary,
        },
    )
    return 0


if __name__ == "__main__":
    run_main(main)

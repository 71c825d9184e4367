"""Global planning benchmark (issue 5): the OMPL planner (several OMPL planners over the same
formulation) against the paper's A* baseline on the same queries (success, plan time, robot
path length), and the hybrid taut/slack planner against taut-only (rigid-guide) planning on
`paper_doorway`. Target: <= 200 ms for OMPL.

    python -m bench.global_planning [--repeats N] [--time-limit S]
"""

from __future__ import annotations

import dataclasses
import statistics
from collections.abc import Callable, Sequence

import numpy as np

from bench.common import print_table, write_json
from core.cli import parser, run_main
from core.occupancy_map import OccupancyGrid
from core.scenario import Scenario
from planning.astar_baseline import astar_baseline
from planning.global_planner import GlobalPath, GlobalPlannerConfig, plan_global, robot_goal
from scenarios import draw_maps

SCENARIO_DIR = draw_maps.HERE
OMPL_PLANNERS = ("rrtconnect", "bitstar", "rrtstar")


def queries() -> list[tuple[str, Scenario, np.ndarray, np.ndarray]]:
    """(name, scenario, q_start, robot goal q): each bundled mission, plus the first leg of
    paper_doorway (start room to the corridor's end), the part a taut pair can do."""
    out = []
    for name in ("open_room", "straight_corridor", "paper_doorway"):
        s = Scenario.load(SCENARIO_DIR / name)
        out.append((name, s, s.initial_q(), robot_goal(s.goal.x, s.goal.y, s.goal.theta, s.model)))
    s = out[-1][1]
    leg = ("paper_doorway leg 1", s, s.initial_q(), robot_goal(12.5, 4.7, 0.0, s.model))
    return [out[0], out[1], leg, out[2]]


def run(
    planner: Callable[..., GlobalPath],
    grid: OccupancyGrid,
    q0: np.ndarray,
    goal: np.ndarray,
    scenario: Scenario,
    config: GlobalPlannerConfig,
    repeats: int,
) -> dict:
    paths = [planner(grid, q0, goal, scenario.model, config) for _ in range(repeats)]
    ok = [p for p in paths if p.ok]
    times = [p.plan_time_ms for p in ok]
    row = {
        "planner": paths[0].planner,
        "success": f"{len(ok)}/{repeats}",
        "success_rate": len(ok) / repeats,
        "time_p50_ms": float(np.percentile(times, 50)) if ok else float("nan"),
        "time_p95_ms": float(np.percentile(times, 95)) if ok else float("nan"),
        "time_all_p50_ms": float(np.percentile([p.plan_time_ms for p in paths], 50)),
        "length_m": statistics.median(p.length for p in ok) if ok else float("nan"),
        "slack_share": statistics.median(float(np.mean(p.modes == 0)) for p in ok)
        if ok
        else float("nan"),
        "status": sorted({p.status for p in paths}),
        "reason": next((p.reason for p in paths if not p.ok), ""),
    }
    return row


def main(argv: Sequence[str] | None) -> int:
    ap = parser("bench.global_planning", __doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=10, help="runs per query and planner")
    ap.add_argument("--time-limit", type=float, default=GlobalPlannerConfig.time_limit)
    args = ap.parse_args(argv)
    if args.repeats < 1 or args.time_limit <= 0:
        ap.error("--repeats and --time-limit must be positive")
    base = GlobalPlannerConfig(time_limit=args.time_limit)
    columns = ["query", "planner", "success", "time_p50_ms", "time_p95_ms", "length_m"]

    rows = []
    for name, scenario, q0, goal in queries():
        grid = OccupancyGrid.load(scenario.map_path)
        for planner_name in OMPL_PLANNERS:
            config = dataclasses.replace(base, planner=planner_name)
            row = run(plan_global, grid, q0, goal, scenario, config, args.repeats)
            rows.append({"query": name, **row})
        row = run(astar_baseline, grid, q0, goal, scenario, base, min(args.repeats, 3))
        rows.append({"query": name, **row})
    print_table("Global planning: OMPL vs the paper's A*", rows, columns)

    name, scenario, q0, goal = queries()[-1]
    grid = OccupancyGrid.load(scenario.map_path)
    variants = [
        ("hybrid", dataclasses.replace(base, planner="rrtconnect")),
        ("hybrid", dataclasses.replace(base, planner="bitstar")),
        ("hybrid, d = 0.10 m", dataclasses.replace(base, planner="rrtconnect", margin=0.10)),
        ("taut only", dataclasses.replace(base, planner="rrtconnect", taut_only=True)),
        ("taut only", dataclasses.replace(base, planner="bitstar", taut_only=True)),
    ]
    rigid = []
    for label, config in variants:
        row = run(plan_global, grid, q0, goal, scenario, config, args.repeats)
        rigid.append({"query": name, "model": label, **row})
    row = run(astar_baseline, grid, q0, goal, scenario, base, 1)
    rigid.append({"query": name, "model": "taut only (paper A*)", **row})
    leg_name, _, _, leg_goal = queries()[2]
    taut = dataclasses.replace(base, planner="rrtconnect", taut_only=True)
    row = run(plan_global, grid, q0, leg_goal, scenario, taut, args.repeats)
    rigid.append({"query": leg_name, "model": "taut only, leg 1 only", **row})
    print_table(
        "paper_doorway: hybrid taut/slack vs taut-only (rigid guide)",
        rigid,
        ["query", "model", "planner", "success", "time_p50_ms", "slack_share", "reason"],
    )
    write_json(
        "global_planning",
        {
            "repeats": args.repeats,
            "time_limit_s": args.time_limit,
            "config": dataclasses.asdict(base),
            "queries": rows,
            "hybrid_vs_taut_only": rigid,
        },
    )
    return 0


if __name__ == "__main__":
    run_main(main)

"""How the cost grows (issue 11): missions per hour against the number of workers (the scenario
suite's local executor), local MPC solve time against horizon knots and against obstacle
circles, and global planning time against map area (10 x 10 to 60 x 60 m office floors drawn
here). Prints the tables, writes bench/out/scaling.json and bench/out/scaling.png. Written
against the planning interface of issue 10 (PersonGoal, GlobalPath.times).

    python -m bench.scaling [--workers 1 2 3] [--missions 4] [--skip-missions]
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from bench.common import OUT_DIR, print_table, stats_ms, write_json
from bench.executors import LocalExecutor
from bench.suite_job import run_job
from control.config import ControlConfig
from domain.occupancy_map import OccupancyGrid
from domain.scenario import Scenario
from planning.config import PlanningConfig
from planning.global_planner import PersonGoal, plan_global
from planning.local_mpc import FastLocalPlanner
from planning.mpc_codegen import can_compile, ensure_library
from runtime.cli import UserError, parser, run_main
from scenarios import catalog
from scenarios.draw_maps import draw

ROOM = 5.0  # office floor: rooms of this size [m]
DOOR = 1.2  # a door in the middle of every wall between two rooms [m]
WALL = 0.2  # [m]
SIZES = (10, 20, 30, 40, 50, 60)  # map side [m]
KNOTS = (8, 15, 25, 40)
OBSTACLES = (2, 6, 12, 20)
MISSION = "open_room"  # short, the same for every worker count


def office_floor(side: float) -> OccupancyGrid:
    """A side x side m floor of ROOM x ROOM m rooms joined by doors in every shared wall."""
    n = round(side / ROOM)
    free = []
    for i in range(n):
        for j in range(n):
            x0, y0 = i * ROOM + WALL, j * ROOM + WALL
            free.append((x0, x0 + ROOM - WALL, y0, y0 + ROOM - WALL))
            mid_x, mid_y = x0 + (ROOM - WALL) / 2, y0 + (ROOM - WALL) / 2
            if i + 1 < n:  # door east
                free.append((x0 + ROOM - WALL, x0 + ROOM, mid_y - DOOR / 2, mid_y + DOOR / 2))
            if j + 1 < n:  # door north
                free.append((mid_x - DOOR / 2, mid_x + DOOR / 2, y0 + ROOM - WALL, y0 + ROOM))
    return draw((n * ROOM + WALL, n * ROOM + WALL), free, f"office_{side}")


def global_scaling(repeats: int) -> list[dict]:
    """Planning time from the first room's centre to the last room's, per map size."""
    s = Scenario.load(catalog.find(catalog.BUNDLED)["open_room"])
    cfg = s.section("planning", PlanningConfig).global_planner
    rows = []
    for side in SIZES:
        grid = office_floor(side)
        c0 = ROOM / 2 + WALL / 2
        c1 = side - ROOM / 2 + WALL / 2
        q0 = np.array([c0 + 0.6, c0, 0.0, 0.0, s.model.leash_length])
        goal = PersonGoal(c1, c1)
        paths = [plan_global(grid, q0, goal, s.model, cfg) for _ in range(repeats)]
        ok = [p for p in paths if p.ok]
        t = stats_ms([p.plan_time_ms * 1e-3 for p in paths])
        rows.append({"side_m": side, "area_m2": side * side, "cells": grid.occupied.size,
                     "success": f"{len(ok)}/{repeats}", "p50_ms": t["p50_ms"],
                     "p95_ms": t["p95_ms"], "max_ms": t["max_ms"]})  # fmt: skip
    return rows


def local_scaling(solves: int) -> tuple[list[dict], list[dict]]:
    """Warm-started solve times along paper_doorway's global path, varying knots, then the
    obstacle circles per footprint; every NLP compiled when there is a C compiler (an
    interpreted one is several times slower and would not compare)."""
    s = Scenario.load(catalog.find(catalog.BUNDLED)["paper_doorway"])
    grid = OccupancyGrid.load(s.map_path)
    cfg = s.section("planning", PlanningConfig)
    goal = PersonGoal(s.goal.x, s.goal.y, s.goal.tolerance, s.goal.theta)
    path = plan_global(grid, s.initial_q(), goal, s.model, cfg.global_planner)
    if not path.ok:
        raise UserError(f"paper_doorway: global planner failed: {path.reason}")
    idx = np.arange(min(solves, len(path.waypoints)))  # consecutive states, as when following

    control = s.section("control", ControlConfig)

    def times(local) -> dict:
        if can_compile():  # each size compiled, like the default NLP
            ensure_library(s.model, local, cfg.safe, control, say=print)
        planner = FastLocalPlanner(s.model, local, cfg.safe, control)
        out, ok = [], 0
        for k, i in enumerate(idx):
            q = path.waypoints[i].copy()
            mode = int(path.modes[i])
            plan = planner.solve(q, mode, path.waypoints, path.modes, grid, t_now=0.1 * k,
                                 times=path.times)  # fmt: skip
            out.append(plan.solve_time_ms * 1e-3)
            ok += plan.status == 0
        st = stats_ms(out)
        return {"p50_ms": st["p50_ms"], "p95_ms": st["p95_ms"], "max_ms": st["max_ms"],
                "ok": f"{ok}/{len(out)}"}  # fmt: skip

    by_knots = [{"knots": n, **times(dataclasses.replace(cfg.local, knots=n))} for n in KNOTS]
    by_obstacles = [
        {"obstacles": n, **times(dataclasses.replace(
            cfg.local, obstacles=dataclasses.replace(cfg.local.obstacles, count=n)))}
        for n in OBSTACLES
    ]  # fmt: skip
    return by_knots, by_obstacles


def mission_scaling(workers: Sequence[int], missions: int) -> list[dict]:
    path = catalog.find(catalog.BUNDLED)[MISSION]
    jobs = [{"scenario": str(path), "name": MISSION, "planner": "default", "profile": "default",
             "seed": s, "timeout_s": 60.0} for s in range(missions)]  # fmt: skip
    rows = []
    for k in workers:
        t0 = time.perf_counter()
        with LocalExecutor(k) as ex:
            done = list(ex.run(run_job, jobs))
        wall = time.perf_counter() - t0
        rows.append({"workers": k, "missions": len(done), "wall_s": wall,
                     "missions_per_hour": 3600 * len(done) / wall,
                     "errors": sum(r["outcome"] == "error" for r in done)})  # fmt: skip
    return rows


def plot(missions: list[dict], knots, obstacles, global_rows) -> None:
    fig, ax = plt.subplots(1, 3, figsize=(15, 4))
    if missions:
        ax[0].plot(
            [r["workers"] for r in missions], [r["missions_per_hour"] for r in missions], "o-"
        )
    ax[0].set(xlabel="workers", ylabel="missions per hour", title=f"{MISSION} missions")
    ax[1].plot([r["knots"] for r in knots], [r["p50_ms"] for r in knots], "o-", label="knots, p50")
    ax[1].plot([r["knots"] for r in knots], [r["p95_ms"] for r in knots], "o--", label="knots, p95")
    ax1b = ax[1].twiny()
    ax1b.plot([r["obstacles"] for r in obstacles], [r["p50_ms"] for r in obstacles], "s-",
              color="C2", label="obstacle circles, p50")  # fmt: skip
    ax1b.set_xlabel("obstacle circles per footprint")
    ax[1].set(xlabel="horizon knots", ylabel="local solve [ms]", title="local MPC (warm)")
    ax[1].legend(loc="upper left", fontsize=8)
    ax1b.legend(loc="lower right", fontsize=8)
    area = [r["area_m2"] for r in global_rows]
    ax[2].plot(area, [r["p50_ms"] for r in global_rows], "o-", label="p50")
    ax[2].plot(area, [r["p95_ms"] for r in global_rows], "o--", label="p95")
    ax[2].set(xlabel="map area [m^2]", ylabel="global plan [ms]", title="global planning")
    ax[2].legend(fontsize=8)
    fig.tight_layout()
    OUT_DIR.mkdir(parents=True, exist_ok=True)
    fig.savefig(OUT_DIR / "scaling.png", dpi=100)
    plt.close(fig)
    print(f"wrote {OUT_DIR / 'scaling.png'}")


def main(argv: Sequence[str] | None) -> int:
    ap = parser("bench.scaling", __doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--missions", type=int, default=4, help="missions per worker count")
    ap.add_argument("--skip-missions", action="store_true", help="only the planners' scaling")
    ap.add_argument("--repeats", type=int, default=3, help="global plans per map size")
    ap.add_argument("--solves", type=int, default=30, help="local solves per configuration")
    args = ap.parse_args(argv)
    if min(args.workers) < 1 or args.missions < 1 or args.repeats < 1 or args.solves < 2:
        raise UserError("--workers, --missions, --repeats must be >= 1 and --solves >= 2")
    global_rows = global_scaling(args.repeats)
    print_table("Global planning time against map area", global_rows, list(global_rows[0]))
    knots, obstacles = local_scaling(args.solves)
    print_table("Local solve time against horizon knots", knots, list(knots[0]))
    print_table("Local solve time against obstacle circles", obstacles, list(obstacles[0]))
    missions = [] if args.skip_missions else mission_scaling(args.workers, args.missions)
    if missions:
        print_table("Missions per hour against workers", missions, list(missions[0]))
    plot(missions, knots, obstacles, global_rows)
    results = {"missions": missions, "local_by_knots": knots, "local_by_obstacles": obstacles,
               "global_by_area": global_rows}  # fmt: skip
    write_json("scaling", results)
    return 0


if __name__ == "__main__":
    run_main(main)

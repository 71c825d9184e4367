"""Local MPC solve time on the states of a guided run on scenarios/paper_doorway (issue 5):
the fast formulation (mode schedules, warm start) against the paper-faithful one (if-else mode
logic, free final time, cold IPOPT) on the same states, and the taut-only variant.

The states come from a closed loop: the global planner's path from the scenario start, the
fast planner replanning at 10 Hz, core.model.step executing each plan's first 0.1 s (slack
phases included where the path has them). The fast planner's times are those of that loop
(warm-started, as in the node); every `--paper-every`-th state is also solved by the fast
planner cold and by the paper-faithful one.

    python -m bench.local_planning [--max-time 80] [--paper-every 10] [--jit]
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from bench.common import print_table, stats_ms, write_json
from core.cli import parser, run_main
from core.model import TAUT, Q, person_position, step
from core.occupancy_map import OccupancyGrid
from core.scenario import Scenario
from planning.config import PlanningConfig
from planning.global_planner import GlobalPlannerConfig, PersonGoal, plan_global
from planning.local_mpc import FastLocalPlanner
from planning.local_mpc_paper import PaperLocalPlanner

PERIOD = 0.1  # the node's replanning period [s]
DEFAULT_SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "paper_doorway"


def closed_loop(
    scenario: Scenario,
    grid: OccupancyGrid,
    cfg: PlanningConfig,
    path,
    max_time: float,
    *,
    taut_only: bool = False,
) -> dict:
    """Guide the pair along `path` with the fast planner; record states and solve stats."""
    params = scenario.model
    planner = FastLocalPlanner(params, cfg.local, cfg.safe)
    q, mode = scenario.initial_q(), TAUT
    goal = scenario.goal
    states, modes, times_s, iters, status = [], [], [], [], []
    t = 0.0
    reached = False
    while t < max_time:
        xh, yh = person_position(Q(*q))
        if math.hypot(xh - goal.x, yh - goal.y) <= goal.tolerance:
            reached = True
            break
        plan = planner.solve(q, mode, path.waypoints, path.modes, grid, t_now=t)
        states.append(q.copy())
        modes.append(mode)
        times_s.append(plan.solve_time_ms * 1e-3)
        iters.append(plan.iterations)
        status.append(plan.status)
        for k in range(5):  # execute 0.1 s of the plan at 50 Hz
            u = plan.input_at(k * PERIOD / 5)
            q, mode, _ = step(q, u, mode, PERIOD / 5, params)
            if taut_only:
                mode, q[4] = TAUT, params.leash_length
        t += PERIOD
    return {
        "states": np.array(states),
        "modes": np.array(modes),
        "times": times_s,
        "iters": iters,
        "status": status,
        "reached": reached,
        "duration_s": t,
    }


def row(name: str, times: Sequence[float], iters: Sequence[int], status: Sequence[int]) -> dict:
    s = stats_ms(times)
    ok = float(np.mean(np.asarray(status) == 0)) if len(status) else 0.0
    return {
        "formulation": name,
        **{k: s[k] for k in ("n", "p50_ms", "p95_ms", "max_ms")},
        "mean_iter": float(np.mean(iters)),
        "success": ok,
    }


def main(argv: Sequence[str] | None) -> int:
    ap = parser("bench.local_planning", __doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(DEFAULT_SCENARIO), help="scenario [paper_doorway]")
    ap.add_argument("--max-time", type=float, default=80.0, help="guided run length [s]")
    ap.add_argument("--jit", action="store_true", help="also the JIT-compiled fast variant")
    ap.add_argument("--paper-every", type=int, default=10, help="paper solves every N states")
    args = ap.parse_args(argv)
    scenario = Scenario.load(args.scenario)
    grid = OccupancyGrid.load(scenario.map_path)
    cfg = scenario.section("planning", PlanningConfig)
    params = scenario.model
    g = scenario.goal
    goal_q = PersonGoal(g.x, g.y, g.tolerance, g.theta)
    path = plan_global(grid, scenario.initial_q(), goal_q, params, cfg.global_planner)
    if not path.ok:
        raise SystemExit(f"global planner failed: {path.reason}")
    run = closed_loop(scenario, grid, cfg, path, args.max_time)
    idx = np.arange(0, len(run["states"]), args.paper_every)
    cold = FastLocalPlanner(params, cfg.local, cfg.safe)
    paper = PaperLocalPlanner(params, cfg.local, cfg.safe)
    cold_t, cold_i, cold_s, pap_t, pap_i, pap_s = [], [], [], [], [], []
    for i in idx:
        q, mode = run["states"][i], int(run["modes"][i])
        for planner, ts, its, ss in ((cold, cold_t, cold_i, cold_s), (paper, pap_t, pap_i, pap_s)):
            planner.reset()
            plan = planner.solve(q, mode, path.waypoints, path.modes, grid, t_now=0.0)
            ts.append(plan.solve_time_ms * 1e-3)
            its.append(plan.iterations)
            ss.append(plan.status)
    warm_sub = [run["times"][i] for i in idx]
    rows = [
        row("fast (warm, all states)", run["times"], run["iters"], run["status"]),
        row(
            "fast (warm, subset)",
            warm_sub,
            [run["iters"][i] for i in idx],
            [run["status"][i] for i in idx],
        ),
        row("fast (cold, subset)", cold_t, cold_i, cold_s),
        row("paper-faithful (subset)", pap_t, pap_i, pap_s),
    ]
    both = [(w, p) for w, p, s in zip(warm_sub, pap_t, pap_s, strict=True) if s == 0]
    speedup = {
        "p50_paper_over_fast_warm": float(np.median(pap_t) / np.median(warm_sub)),
        "p95_paper_over_fast_warm": float(np.percentile(pap_t, 95) / np.percentile(warm_sub, 95)),
        "p50_paper_over_fast_cold": float(np.median(pap_t) / np.median(cold_t)),
        "p50_where_paper_succeeded": float(np.median([p / w for w, p in both])) if both else None,
    }
    # A rigid guide: the same planners with a taut-only global path and model.
    taut_cfg = GlobalPlannerConfig(**{**cfg.global_planner.__dict__, "taut_only": True})
    taut_path = plan_global(grid, scenario.initial_q(), goal_q, params, taut_cfg)
    slack_share = float(np.mean(run["modes"] == 0))
    extra: dict = {
        "hybrid": {
            "reached_goal": run["reached"],
            "duration_s": run["duration_s"],
            "slack_state_share": slack_share,
            "global_status": path.status,
            "global_plan_ms": path.plan_time_ms,
        },
        "taut_only": {
            "global_status": taut_path.status,
            "global_reason": taut_path.reason,
            "global_plan_ms": taut_path.plan_time_ms,
        },
    }
    # Variants of the fast formulation on their own closed loops.
    variants = {"fast, free final time": replace(cfg.local, free_final_time=True)}
    if args.jit:
        variants["fast, JIT-compiled"] = replace(cfg.local, jit=True)
    for name, local in variants.items():
        v = closed_loop(scenario, grid, replace(cfg, local=local), path, args.max_time)
        rows.append(row(name, v["times"], v["iters"], v["status"]))
        extra[name] = {"reached_goal": v["reached"], "duration_s": v["duration_s"]}
    if taut_path.ok:
        taut_run = closed_loop(scenario, grid, cfg, taut_path, args.max_time, taut_only=True)
        rows.append(
            row("fast, taut-only model", taut_run["times"], taut_run["iters"], taut_run["status"])
        )
        extra["taut_only"].update(
            reached_goal=taut_run["reached"], duration_s=taut_run["duration_s"]
        )
    cols = ("formulation", "n", "p50_ms", "p95_ms", "max_ms", "mean_iter", "success")
    print_table(
        f"Local MPC solve time, {scenario.name} guided run "
        f"({cfg.local.knots} knots, {cfg.local.horizon_s} s horizon)",
        rows,
        cols,
    )
    print("speed-up:", {k: (round(v, 1) if v is not None else None) for k, v in speedup.items()})
    print("runs:", extra)
    write_json(
        "local_planning",
        {
            "rows": rows,
            "speedup": speedup,
            "runs": extra,
            "config": {
                "knots": cfg.local.knots,
                "horizon_s": cfg.local.horizon_s,
                "paper_every": args.paper_every,
            },
        },
    )
    return 0


if __name__ == "__main__":
    run_main(main)

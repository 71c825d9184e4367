"""Local MPC solve time on the states of a guided run on scenarios/paper_doorway (issue 10):
the fast formulation (mode schedules as parameters, warm-started IPOPT) against the
paper-faithful one (the paper's mixed-integer program over the modes, bonmin B-BB, free final
time, cold) on the same states, with variants of the fast one on their own closed loops.

The states come from a closed loop: the global planner's path from the scenario start, the
fast planner replanning at 10 Hz, its input executed through control's acceleration limiter
at 100 Hz and domain.model.step (slack phases included where the path has them). The fast
planner's times are those of that loop (warm-started, as in the node); every
`--paper-every`-th state is also solved by the fast planner cold and by the paper-faithful
one. Solves run with iteration budgets only (lockstep mode), so the table measures the
solvers, not deadlines; the speed ratio is taken on the states where both succeed.

    python -m bench.local_planning [--max-time 80] [--paper-every 10]
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from bench.common import print_table, stats_ms, write_json
from control.config import ControlConfig
from control.plan_follower import AccelLimiter
from domain.model import TAUT, Q, U, person_position, step
from domain.occupancy_map import OccupancyGrid
from domain.scenario import Scenario
from planning.config import PlanningConfig
from planning.global_planner import GlobalPlannerConfig, PersonGoal, plan_global
from planning.local_mpc import FastLocalPlanner
from planning.local_mpc_paper import PaperLocalPlanner
from planning.mpc_codegen import can_compile, ensure_library
from runtime.cli import parser, run_main

PERIOD = 0.1  # the node's replanning period [s]
DEFAULT_SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "paper_doorway"


def closed_loop(
    scenario: Scenario,
    grid: OccupancyGrid,
    cfg: PlanningConfig,
    control: ControlConfig,
    path,
    max_time: float,
    *,
    taut_only: bool = False,
    idle_s: float = 0.0,
) -> dict:
    """Guide the pair along `path` with the fast planner; record states and solve stats.
    `idle_s`: sleep this long before each solve, as the node waits between its replans (the
    solve then starts with caches other work has used meanwhile)."""
    params = scenario.model
    planner = FastLocalPlanner(params, cfg.local, cfg.safe, control)
    limiter = AccelLimiter(control.max_accel, control.max_yaw_accel)
    ticks = round(PERIOD * control.rate_hz)
    q, mode = scenario.initial_q(), TAUT
    goal = scenario.goal
    states, modes, times_s, iters, status = [], [], [], [], []
    clearance = math.inf
    t = 0.0
    reached = False
    times = path.times
    while t < max_time:
        xh, yh = person_position(Q(*q))
        if math.hypot(xh - goal.x, yh - goal.y) <= goal.tolerance:
            reached = True
            break
        u_now = np.array(limiter.command)
        if idle_s > 0.0:
            time.sleep(idle_s)
        plan = planner.solve(
            q, mode, path.waypoints, path.modes, grid, t_now=t, times=times, u_now=u_now
        )
        states.append(q.copy())
        modes.append(mode)
        times_s.append(plan.solve_time_ms * 1e-3)
        iters.append(plan.iterations)
        status.append(plan.status)
        for k in range(ticks):  # control's 100 Hz loop executes 0.1 s of the plan
            u = limiter.step(U(*plan.input_at(k * control.period_s)), control.period_s)
            q, mode, _ = step(q, np.array(u), mode, control.period_s, params)
            if taut_only:
                mode, q[4] = TAUT, params.leash_length
            xh, yh = person_position(Q(*q))
            clearance = min(
                clearance,
                float(grid.distance_at(q[0], q[1], blocked=True)) - params.robot_radius,
                float(grid.distance_at(xh, yh, blocked=True)) - params.person_radius,
            )
        t += PERIOD
    return {
        "states": np.array(states),
        "modes": np.array(modes),
        "times": times_s,
        "iters": iters,
        "status": status,
        "reached": reached,
        "duration_s": t,
        "min_clearance_m": clearance,
    }


def row(name: str, times: Sequence[float], iters: Sequence[int], status: Sequence[int]) -> dict:
    s = stats_ms(times)
    ok = float(np.mean(np.asarray(status) == 0)) if len(status) else 0.0
    return {
        "formulation": name,
        **{k: s.get(k, float("nan")) for k in ("n", "p50_ms", "p95_ms", "p99_ms", "max_ms")},
        "mean_iter": float(np.mean(iters)) if len(iters) else float("nan"),
        "success": ok,
    }


def loop_summary(run: dict) -> dict:
    return {
        "reached_goal": run["reached"],
        "duration_s": run["duration_s"],
        "min_clearance_m": run["min_clearance_m"],
    }


def main(argv: Sequence[str] | None) -> int:
    ap = parser("bench.local_planning", __doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(DEFAULT_SCENARIO), help="scenario [paper_doorway]")
    ap.add_argument("--max-time", type=float, default=80.0, help="guided run length [s]")
    ap.add_argument("--paper-every", type=int, default=10, help="paper solves every N states")
    args = ap.parse_args(argv)
    scenario = Scenario.load(args.scenario)
    grid = OccupancyGrid.load(scenario.map_path)
    cfg = scenario.section("planning", PlanningConfig)
    control = scenario.section("control", ControlConfig)
    params = scenario.model
    g = scenario.goal
    goal_q = PersonGoal(g.x, g.y, g.tolerance, g.theta)
    path = plan_global(grid, scenario.initial_q(), goal_q, params, cfg.global_planner)
    if not path.ok:
        raise SystemExit(f"global planner failed: {path.reason}")
    run = closed_loop(scenario, grid, cfg, control, path, args.max_time)
    idx = np.arange(0, len(run["states"]), args.paper_every)
    cold = FastLocalPlanner(params, cfg.local, cfg.safe, control)
    paper = PaperLocalPlanner(params, cfg.local, cfg.safe, control)
    cold_t, cold_i, cold_s, pap_t, pap_i, pap_s = [], [], [], [], [], []
    times = path.times
    for i in idx:
        q, mode = run["states"][i], int(run["modes"][i])
        for planner, ts, its, ss in ((cold, cold_t, cold_i, cold_s), (paper, pap_t, pap_i, pap_s)):
            planner.reset()
            plan = planner.solve(q, mode, path.waypoints, path.modes, grid, t_now=0.0, times=times)
            ts.append(plan.solve_time_ms * 1e-3)
            its.append(plan.iterations)
            ss.append(plan.status)
    warm_sub = [run["times"][i] for i in idx]
    warm_sub_s = [run["status"][i] for i in idx]
    rows = [
        row("fast (warm, all states)", run["times"], run["iters"], run["status"]),
        row("fast (warm, subset)", warm_sub, [run["iters"][i] for i in idx], warm_sub_s),
        row("fast (cold, subset)", cold_t, cold_i, cold_s),
        row("paper MINLP, bonmin (subset)", pap_t, pap_i, pap_s),
    ]
    both = [
        (w, c, p)
        for w, c, p, ws, cs, ps in zip(
            warm_sub, cold_t, pap_t, warm_sub_s, cold_s, pap_s, strict=True
        )
        if ws == cs == ps == 0
    ]
    ratio: dict = {"states_all_succeed": len(both), "states": len(idx)}
    if both:
        w, c, p = (np.array(x) for x in zip(*both, strict=True))
        ratio.update(
            p50_paper_over_fast_warm=float(np.median(p) / np.median(w)),
            p95_paper_over_fast_warm=float(np.percentile(p, 95) / np.percentile(w, 95)),
            p50_paper_over_fast_cold=float(np.median(p) / np.median(c)),
            median_per_state_paper_over_warm=float(np.median(p / w)),
        )
    # A rigid guide: the same planners with a taut-only global path and model.
    taut_cfg = GlobalPlannerConfig(**{**cfg.global_planner.__dict__, "taut_only": True})
    taut_path = plan_global(grid, scenario.initial_q(), goal_q, params, taut_cfg)
    extra: dict = {
        "fast": {
            **loop_summary(run),
            "slack_state_share": float(np.mean(run["modes"] == 0)),
            "global_status": path.status,
            "global_plan_ms": path.plan_time_ms,
            "reference_times": "global plan" if len(times) else "arc length",
        },
        "taut_only": {
            "global_status": taut_path.status,
            "global_reason": taut_path.reason,
            "global_plan_ms": taut_path.plan_time_ms,
        },
    }
    # Variants of the fast formulation on their own closed loops. "tracking" adds the
    # time-parameterised reference's stage cost to the chase of q_target.
    tracking = replace(cfg.local.weights, track=2.0)
    variants = {
        "fast, tracking the reference at every knot": replace(cfg.local, weights=tracking),
        "fast, free final time": replace(cfg.local, free_final_time=True),
    }
    variants["fast, interpreted NLP (no build-time library)"] = replace(cfg.local, compiled=False)
    variants["fast, warm solves stop at the first acceptable iterate (12-18 morning)"] = replace(
        cfg.local, warm_acceptable_iterations=1
    )
    variants["fast, warm solves stop at two acceptable iterates (12-17)"] = replace(
        cfg.local, warm_acceptable_iterations=2
    )
    variants["fast, warm solves from barrier 1e-3 to complementarity 1e-4 (12-18b)"] = replace(
        cfg.local, warm_mu_init=1e-3, warm_complementarity_tol=1e-4
    )
    shared_only = replace(cfg.local, obstacles=replace(cfg.local.obstacles, knot_nearest=False))
    w = cfg.local.weights
    paper_slack = replace(cfg.local, weights=replace(w, s_slack_scheduled=w.s_slack))
    if can_compile():  # timed compiled, like the default
        for local in (shared_only, paper_slack):
            ensure_library(scenario.model, local, cfg.safe, control, say=print)
    variants["fast, shared obstacle circles only (12-18 morning)"] = shared_only
    variants["fast, the paper's S_l on the fixed schedules (12-18b)"] = paper_slack
    gauss_newton = replace(cfg.local, hessian="gauss-newton")
    variants["fast, Gauss-Newton Hessian in warm starts"] = gauss_newton
    for name, local in variants.items():
        v = closed_loop(scenario, grid, replace(cfg, local=local), control, path, args.max_time)
        rows.append(row(name, v["times"], v["iters"], v["status"]))
        extra[name] = loop_summary(v)
    # The node sleeps between replans; the same closed loop with that idle time shows what the
    # idle time costs a solve (README: about twice the time of back-to-back solves).
    idle_name = "fast, idle 90 ms before each solve (as the node)"
    idle = closed_loop(scenario, grid, cfg, control, path, args.max_time, idle_s=0.09)
    rows.append(row(idle_name, idle["times"], idle["iters"], idle["status"]))
    extra[idle_name] = loop_summary(idle)
    if taut_path.ok:
        taut_run = closed_loop(
            scenario, grid, cfg, control, taut_path, args.max_time, taut_only=True
        )
        rows.append(
            row("fast, taut-only model", taut_run["times"], taut_run["iters"], taut_run["status"])
        )
        extra["taut_only"].update(loop_summary(taut_run))
    cols = ("formulation", "n", "p50_ms", "p95_ms", "p99_ms", "max_ms", "mean_iter", "success")
    print_table(
        f"Local MPC solve time, {scenario.name} guided run "
        f"({cfg.local.knots} knots, {cfg.local.horizon_s} s horizon)",
        rows,
        cols,
    )
    print("paper / fast on the states where all succeed:", ratio)
    print("closed loops:", extra)
    write_json(
        "local_planning",
        {
            "rows": rows,
            "ratio": ratio,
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

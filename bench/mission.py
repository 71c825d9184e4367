"""The guided mission on many seeds (issue 7's target): on `paper_doorway`, the person must reach
the goal with no collision of robot or person, with a slack phase at the narrow doorway, in
<= 75 s (aim 60 s), on every one of 20 seeds. Runs in the lockstep runtime (deterministic, faster
than real time), two seeds at a time on the 2 cores, each in a fresh process.

    python -m bench.mission [--seeds 20] [--scenario S] [--workers 2]
"""

from __future__ import annotations

import argparse
import dataclasses
import multiprocessing
import tempfile
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

from apps.run_lockstep import run_mission
from bench.common import print_table, write_json
from domain.scenario import Scenario

DOORWAY_X = (12.5, 16.0)  # robot x range of a slack phase "at the second doorway" [m]
TARGET_S, AIM_S = 75.0, 60.0


def one(scenario_path: str, seed: int, timeout_s: float) -> dict:
    scenario = dataclasses.replace(Scenario.load(scenario_path), timeout_s=timeout_s)
    with tempfile.TemporaryDirectory() as tmp:
        r = run_mission(scenario, seed, Path(tmp))
    m = r.metrics
    door = [
        e for e in m.get("slack_episodes", []) if DOORWAY_X[0] <= e["robot_xy"][0] <= DOORWAY_X[1]
    ]
    ttg = m.get("time_to_goal_s")
    clear = m.get("min_clearance_m", {})
    ok = bool(m.get("success")) and bool(door) and ttg is not None and ttg <= TARGET_S
    return {
        "seed": seed,
        "outcome": r.outcome,
        "time_to_goal_s": ttg if ttg is not None else float("nan"),
        "collisions": m.get("robot_collisions", 0) + m.get("person_collisions", 0),
        "slack_at_door": len(door),
        "still_at_door_s": max((e["person_still_s"] for e in door), default=0.0),
        "min_clear_robot_m": clear.get("robot", float("nan")),
        "min_clear_person_m": clear.get("person", float("nan")),
        "min_clear_leash_m": clear.get("leash", float("nan")),
        "solve_p95_ms": m.get("local_solve_time_ms", {}).get("p95", float("nan")),
        "loc_rms_cm": 100 * (m.get("localization_error", {}).get("position_rms_m") or float("nan")),
        "track_rms_m": m.get("tracking_error", {}).get("position_rms_m") or float("nan"),
        "wall_s": r.wall_s,
        "rt_factor": r.sim_s / r.wall_s if r.wall_s else float("nan"),
        "meets_target": ok,
    }


def main() -> None:
    ap = argparse.ArgumentParser(prog="bench.mission", description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="scenarios/paper_doorway/scenario.yaml")
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument(
        "--timeout", type=float, default=80.0, help="simulated s; > 75 s misses the target anyway"
    )
    args = ap.parse_args()
    rows = []
    # One fresh process per mission, as `python -m apps.run_lockstep` runs one: missions run one
    # after another in the same process were seen to time out (state carried between missions
    # is an open issue, see the README), and OMPL's process-global RNG depends on earlier calls.
    fresh = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(args.workers, mp_context=fresh, max_tasks_per_child=1) as pool:
        futures = [pool.submit(one, args.scenario, s, args.timeout) for s in range(args.seeds)]
        for done in as_completed(futures):
            r = done.result()
            rows.append(r)
            print(
                f"[{len(rows):2d}/{args.seeds}] seed {r['seed']:2d}: {r['outcome']}, "
                f"{r['time_to_goal_s']:.1f} s to goal, {r['wall_s']:.0f} s wall",
                flush=True,
            )
    rows.sort(key=lambda r: r["seed"])
    cols = ["seed", "outcome", "time_to_goal_s", "collisions", "slack_at_door", "still_at_door_s",
            "min_clear_robot_m", "min_clear_person_m", "min_clear_leash_m", "solve_p95_ms",
            "loc_rms_cm", "track_rms_m", "wall_s", "rt_factor", "meets_target"]  # fmt: skip
    print_table(f"Guided mission, {args.seeds} seeds, lockstep", rows, cols)
    ttg = np.array([r["time_to_goal_s"] for r in rows])
    summary = {
        "seeds": args.seeds,
        "meets_target": int(sum(r["meets_target"] for r in rows)),
        "successes": int(sum(r["outcome"] == "success" for r in rows)),
        "collisions": int(sum(r["collisions"] for r in rows)),
        "time_to_goal_p50_s": float(np.nanmedian(ttg)),
        "time_to_goal_max_s": float(np.nanmax(ttg)),
        "target_s": TARGET_S,
        "aim_s": AIM_S,
    }
    print(
        f"\n{summary['meets_target']}/{args.seeds} seeds meet the target (success, no collision, "
        f"slack at the doorway, <= {TARGET_S:.0f} s); time to goal p50 "
        f"{summary['time_to_goal_p50_s']:.1f} s, max {summary['time_to_goal_max_s']:.1f} s"
    )
    write_json("mission", {"summary": summary, "runs": rows})


if __name__ == "__main__":
    main()

"""Metrics of a guided run, computed from its LCM log alone (architecture §6, issue 7):
success, time to goal, collisions, minimum clearances of robot, person and leash, slack
episodes and the person's speed during them, solve-time and control-period statistics,
localization and tracking errors against the simulator's ground truth, planning's recoveries
and plan note, and the time to goal against the first plan's own estimate. The runner adds
`outcome` and `outcome_reason`."""

from __future__ import annotations

import json

import numpy as np

from domain.model import SLACK, ModelParams
from domain.occupancy_map import OccupancyGrid
from domain.se2 import wrap_angle
from evaluation.mission_log import MissionLog
from planning.safe_plan import NO_SOLVE, STATUS_SAFE_STOP
from runtime.input_bounds import guide_goal_check

MIN_SLACK_EPISODE_S = 0.3  # shorter dips below F_bar are load-cell noise, not a slack phase
LEASH_SAMPLES = 12  # points checked along the leash for its clearance
STILL_SPEED = 0.05  # the paper's "standing still" during a slack phase [m/s]


def summary_stats(a: np.ndarray) -> dict:
    """n, mean, p50, p95, p99 and max of the finite values of `a` (just n when there are none);
    the one summary used by metrics.json and the benchmarks."""
    a = np.asarray(a, dtype=float)
    a = a[np.isfinite(a)]
    if a.size == 0:
        return {"n": 0}
    return {
        "n": int(a.size),
        "mean": float(a.mean()),
        "p50": float(np.percentile(a, 50)),
        "p95": float(np.percentile(a, 95)),
        "p99": float(np.percentile(a, 99)),
        "max": float(a.max()),
    }


def _episodes(t: np.ndarray, flag: np.ndarray, min_s: float) -> list[tuple[int, int]]:
    """Index ranges [i, j) where `flag` holds for at least `min_s` seconds."""
    out, start = [], None
    for i, f in enumerate(np.append(flag, False)):
        if f and start is None:
            start = i
        elif not f and start is not None:
            if t[min(i, len(t) - 1)] - t[start] >= min_s:
                out.append((start, i))
            start = None
    return out


def _interp_xy(t_ref: np.ndarray, x: np.ndarray, y: np.ndarray, t: np.ndarray) -> tuple:
    return np.interp(t, t_ref, x), np.interp(t, t_ref, y)


def mission_map(log: MissionLog, fallback: OccupancyGrid | None = None) -> OccupancyGrid | None:
    msg = log.last("map")
    return OccupancyGrid.from_lcm(msg) if msg is not None else fallback


def accepted_goals(log: MissionLog) -> list:
    """The log's `guide_goal` messages that planning acts on (valid, within
    `guide_goal_check`'s bounds): a malformed goal on the channel (a fault, a bad client) is
    dropped by planning, so it must not become the goal the mission is judged against."""
    return [
        g for g in log.messages.get("guide_goal", []) if g.valid and guide_goal_check(g) is None
    ]


def compute_metrics(
    log: MissionLog, params: ModelParams | None = None, grid: OccupancyGrid | None = None
) -> dict:
    params = params or ModelParams()
    grid = mission_map(log, grid)
    out: dict = {"log": str(log.path), "undecodable_events": log.undecodable}
    goals = accepted_goals(log)
    goal = goals[-1] if goals else None
    gt = log.series(
        "sim_ground_truth",
        "robot_x", "robot_y", "robot_theta", "person_x", "person_y", "person_vx", "person_vy",
        "leash_length", "tension", "mode", "robot_collisions", "person_collisions",
    )  # fmt: skip
    t = gt["t"]
    if t.size and goal is not None:
        d_goal = np.hypot(gt["person_x"] - goal.x, gt["person_y"] - goal.y)
        reached = np.flatnonzero(d_goal <= goal.tolerance)
        t0 = goals[0].utime * 1e-6
        out["goal"] = {"x": goal.x, "y": goal.y, "tolerance": goal.tolerance}
        out["time_to_goal_s"] = float(t[reached[0]] - t0) if reached.size else None
        out["final_person_to_goal_m"] = float(d_goal[-1])
        out["robot_collisions"] = int(gt["robot_collisions"][-1])
        out["person_collisions"] = int(gt["person_collisions"][-1])
        out["success"] = (
            bool(reached.size) and out["robot_collisions"] + out["person_collisions"] == 0
        )
        out["duration_s"] = float(t[-1] - t[0])
        speed = np.hypot(gt["person_vx"], gt["person_vy"])
        slack = _episodes(t, gt["mode"] == SLACK, MIN_SLACK_EPISODE_S)
        out["slack_episodes"] = [
            {
                "start_s": float(t[i] - t0),
                "duration_s": float(t[j - 1] - t[i]),
                "robot_xy": [float(gt["robot_x"][i]), float(gt["robot_y"][i])],
                "person_speed_mean": float(speed[i:j].mean()),
                "person_speed_max": float(speed[i:j].max()),
                "person_speed_min": float(speed[i:j].min()),
                # the person needs ~0.5 s to come to rest once the pull stops
                "person_still_s": float(np.sum(np.diff(t[i:j]) * (speed[i : j - 1] < STILL_SPEED))),
                "tension_mean": float(gt["tension"][i:j].mean()),
            }
            for i, j in slack
        ]
        out["person_speed"] = summary_stats(speed)
        if grid is not None:
            out["min_clearance_m"] = _clearances(grid, gt, params)
    else:
        out["success"] = None
        out["note"] = "no sim_ground_truth or guide_goal in the log: outcome metrics need both"
    plans = log.series("local_plan", "solve_time_ms", "status")
    if plans["t"].size:
        # Only plans from a solve: the node's stops while it waits for a state took no solver
        # time, and counted as 0 ms they pulled the quantiles down (25 of 518 plans in a
        # `make run-robot`, 12-25).
        solved = np.array([m.solver != NO_SOLVE for m in log.messages["local_plan"]])
        out["local_solve_time_ms"] = summary_stats(plans["solve_time_ms"][solved])
        out["local_solves"] = {
            "n": int(solved.sum()),
            "failed": int((solved & (plans["status"] == STATUS_SAFE_STOP)).sum()),
            "plans_without_solve": int((~solved).sum()),
        }
        out["local_plan_rate_hz"] = _rate(plans["t"])
        out["local_plan_status_counts"] = {
            str(int(s)): int((plans["status"] == s).sum()) for s in np.unique(plans["status"])
        }
    cmd_t = np.array(log.log_utimes.get("interface", []), dtype=float) * 1e-6
    if cmd_t.size > 2:
        period = np.diff(cmd_t) * 1e3
        out["control_period_ms"] = summary_stats(period)
        out["control_jitter_ms"] = summary_stats(np.abs(period - 10.0))
    if t.size:
        out["localization_error"] = _pose_error(log, gt)
        out["tracking_error"] = _tracking_error(log, gt)
    status = log.last("status_control")
    if status is not None:
        out["control_status_detail"] = json.loads(status.detail or "{}")
    out.update(_planning_report(log))
    first_plan = next((p for p in log.messages.get("global_path", []) if p.valid), None)
    if first_plan is not None:
        # The goal is to arrive within 1.5x the first feasible plan's own estimate.
        out["plan_time_estimate_s"] = float(first_plan.time_estimate_s)
        ttg = out.get("time_to_goal_s")
        if ttg is not None and first_plan.time_estimate_s > 0:
            out["time_to_goal_over_estimate"] = float(ttg / first_plan.time_estimate_s)
    return out


def _planning_report(log: MissionLog) -> dict:
    """Recoveries (time, kind, reason) and the goal note, from planning's last heartbeat."""
    status = log.last("status_planning")
    if status is None:
        return {}
    detail = json.loads(status.detail or "{}")
    return {
        "recoveries": detail.get("recoveries", []),
        "recovery_count": int(detail.get("recovery_count", 0)),
        "plan_note": detail.get("plan_note", ""),
        "planning_unreachable": detail.get("unreachable", ""),
    }


def _rate(t: np.ndarray) -> float:
    return float((t.size - 1) / (t[-1] - t[0])) if t.size > 1 and t[-1] > t[0] else 0.0


def _clearances(grid: OccupancyGrid, gt: dict, params: ModelParams) -> dict:
    rx, ry, hx, hy = gt["robot_x"], gt["robot_y"], gt["person_x"], gt["person_y"]
    s = np.linspace(0.0, 1.0, LEASH_SAMPLES)[:, None]
    lx, ly = hx + s * (rx - hx), hy + s * (ry - hy)
    return {
        "robot": float(grid.distance_at(rx, ry).min() - params.robot_radius),
        "person": float(grid.distance_at(hx, hy).min() - params.person_radius),
        "leash": float(grid.distance_at(lx, ly).min()),
    }


def _pose_error(log: MissionLog, gt: dict) -> dict:
    pose = log.series("robot_pose", "x", "y", "theta", "status")
    if not pose["t"].size:
        return {"n": 0}
    ok = pose["status"] == 0
    gx, gy = _interp_xy(gt["t"], gt["robot_x"], gt["robot_y"], pose["t"])
    gth = np.interp(pose["t"], gt["t"], np.unwrap(gt["robot_theta"]))
    pos = np.hypot(pose["x"] - gx, pose["y"] - gy)
    ang = np.abs(wrap_angle(pose["theta"] - gth))
    return {
        "position_rms_m": float(np.sqrt(np.mean(pos[ok] ** 2))) if ok.any() else None,
        "position_max_m": float(pos[ok].max()) if ok.any() else None,
        "heading_rms_deg": float(np.degrees(np.sqrt(np.mean(ang[ok] ** 2)))) if ok.any() else None,
        "share_ok": float(ok.mean()),
    }


def _tracking_error(log: MissionLog, gt: dict) -> dict:
    hs = log.series("human_state", "x", "y", "valid")
    if not hs["t"].size:
        return {"n": 0}
    ok = hs["valid"] > 0
    gx, gy = _interp_xy(gt["t"], gt["person_x"], gt["person_y"], hs["t"])
    err = np.hypot(hs["x"] - gx, hs["y"] - gy)
    return {
        "position_rms_m": float(np.sqrt(np.mean(err[ok] ** 2))) if ok.any() else None,
        "position_max_m": float(err[ok].max()) if ok.any() else None,
        "share_valid": float(ok.mean()),
    }

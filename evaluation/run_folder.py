"""A run folder: its name, its files (run.lcmlog, run.json, metrics.json, the plots, run.mcap)
and the report written into it at the end of a run, by the launcher, the lockstep runner or
`apps.report` alone."""

from __future__ import annotations

import json
from datetime import UTC, datetime
from pathlib import Path

from domain.errors import InputError
from domain.model import ModelParams
from domain.occupancy_map import OccupancyGrid
from domain.scenario import Scenario
from evaluation.mission_log import MissionLog
from evaluation.mission_metrics import compute_metrics, mission_map
from evaluation.mission_plots import plot_tension_speed, plot_trajectories

LOG_NAME = "run.lcmlog"
MCAP_NAME = "run.mcap"
RUNS_DIR = Path("runs")


class RunFolderError(InputError):
    """A run folder or log that is not there."""


def new_run_dir(scenario_name: str, seed: int, root: Path = RUNS_DIR) -> Path:
    """A new folder, never one another run (started the same second) already made."""
    stamp = datetime.now(UTC).strftime("%Y%m%d-%H%M%S")
    root.mkdir(parents=True, exist_ok=True)
    for n in range(1, 1000):
        path = root / f"{scenario_name}-seed{seed}-{stamp}{'' if n == 1 else f'-{n}'}"
        try:
            path.mkdir()
        except FileExistsError:
            continue
        return path
    raise FileExistsError(f"{root}: no free run folder name for {scenario_name}-seed{seed}")


def log_path_of(run: str | Path) -> Path:
    """A run folder's log, or the log file itself; a missing one is the user's mistake."""
    run = Path(run)
    log_path = run / LOG_NAME if run.is_dir() else run
    if not log_path.exists():
        raise RunFolderError(f"{log_path}: no such log")
    return log_path


def write_run_info(run_dir: Path, scenario: Scenario, seed: int, runtime: str, **extra) -> None:
    """run.json: what the log alone cannot tell (the scenario file, the seed, the runtime...)."""
    info = {"scenario": str(scenario.path.resolve()), "seed": seed, "runtime": runtime, **extra}
    (run_dir / "run.json").write_text(json.dumps(info, indent=2))


def write_report(
    log_path: Path,
    out_dir: Path,
    params: ModelParams,
    grid: OccupancyGrid | None = None,
    run_info: dict | None = None,
) -> dict:
    """metrics.json, trajectories.png and tension_speed.png in `out_dir`; returns the metrics.
    `run_info` (outcome, runtime, ...) is what the log alone cannot tell; it joins the metrics."""
    log = MissionLog.load(log_path, channels=_REPORT_CHANNELS)
    metrics = compute_metrics(log, params, grid)
    grid = mission_map(log, grid)
    plots = []
    if log.has("sim_ground_truth"):
        if grid is not None:
            plots.append(plot_trajectories(log, grid, params, out_dir / "trajectories.png"))
        plots.append(plot_tension_speed(log, params, out_dir / "tension_speed.png"))
    metrics["plots"] = [str(p) for p in plots]
    metrics.update(run_info or {})
    (out_dir / "metrics.json").write_text(json.dumps(metrics, indent=2, default=float))
    return metrics


_REPORT_CHANNELS = (
    "sim_ground_truth", "guide_goal", "map", "local_plan", "global_path", "interface",
    "robot_pose", "human_state", "leash_tension", "status_control", "status_planning",
    "hybrid_state",
)  # fmt: skip


def summary_lines(metrics: dict) -> list[str]:
    """A few lines a person reads at the end of a run."""
    lines = []
    ok = metrics.get("success")
    ttg = metrics.get("time_to_goal_s")
    lines.append(
        f"outcome: {'SUCCESS' if ok else 'FAILED' if ok is not None else 'unknown'}"
        + (f", person at the goal after {ttg:.1f} s" if ttg is not None else "")
    )
    if "robot_collisions" in metrics:
        lines.append(
            f"collisions: robot {metrics['robot_collisions']}, "
            f"person {metrics['person_collisions']}"
        )
    c = metrics.get("min_clearance_m")
    if c:
        lines.append(
            f"min clearance: robot {c['robot']:.2f} m, person {c['person']:.2f} m, "
            f"leash {c['leash']:.2f} m"
        )
    slack = metrics.get("slack_episodes", [])
    if slack:
        desc = ", ".join(
            f"{e['duration_s']:.1f}s at t={e['start_s']:.0f}s "
            f"(person {e['person_speed_mean']:.2f} m/s)"
            for e in slack
        )
        lines.append(f"slack episodes: {len(slack)}: {desc}")
    s = metrics.get("local_solve_time_ms")
    if s and s.get("n"):
        lines.append(
            f"local solve: p50 {s['p50']:.1f} ms, p95 {s['p95']:.1f} ms, "
            f"p99 {s['p99']:.1f} ms, max {s['max']:.1f} ms"
        )
    solves = metrics.get("local_solves")
    if solves and solves["n"]:
        lines.append(
            f"local solves: {solves['failed']} of {solves['n']} failed "
            f"({100 * solves['failed'] / solves['n']:.1f} %); "
            f"{solves['plans_without_solve']} stops published without a solve"
        )
    loc = metrics.get("localization_error", {})
    if loc.get("position_rms_m") is not None:
        lines.append(
            f"localization RMS: {loc['position_rms_m'] * 100:.1f} cm, "
            f"{loc['heading_rms_deg']:.2f} deg"
        )
    trk = metrics.get("tracking_error", {})
    if trk.get("position_rms_m") is not None:
        lines.append(f"person tracking RMS: {trk['position_rms_m']:.3f} m")
    return lines

"""Pictures of a guided run: the map with the robot's and the person's trajectories and
snapshots of the pair (the paper's Fig. 7), and tension against F_bar with the person's speed
over time (the paper's Fig. 8). Headless (Agg)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from domain.model import SLACK, ModelParams
from domain.occupancy_map import OccupancyGrid
from evaluation.mission_log import MissionLog
from evaluation.mission_metrics import accepted_goals

SNAPSHOT_EVERY_S = 5.0


def plot_trajectories(
    log: MissionLog, grid: OccupancyGrid, params: ModelParams, path: Path
) -> Path:
    gt = log.series("sim_ground_truth", "robot_x", "robot_y", "person_x", "person_y", "mode")
    x0, x1, y0, y1 = grid.extent
    fig, ax = plt.subplots(figsize=(12, 12 * (y1 - y0) / (x1 - x0) + 1))
    ax.imshow(grid.occupied, origin="lower", extent=(x0, x1, y0, y1), cmap="Greys", alpha=0.85)
    ax.plot(gt["robot_x"], gt["robot_y"], color="tab:blue", lw=1.5, label="robot")
    ax.plot(gt["person_x"], gt["person_y"], color="tab:orange", lw=1.5, label="person")
    slack = gt["mode"] == SLACK
    ax.scatter(gt["person_x"][slack], gt["person_y"][slack], s=4, color="tab:red",
               label="person while slack", zorder=3)  # fmt: skip
    t = gt["t"]
    if t.size:
        for k in np.searchsorted(t, np.arange(t[0], t[-1], SNAPSHOT_EVERY_S)):
            rx, ry, hx, hy = (gt[c][k] for c in ("robot_x", "robot_y", "person_x", "person_y"))
            style = ":" if gt["mode"][k] == SLACK else "-"
            ax.plot([rx, hx], [ry, hy], style, color="k", lw=1)
            ax.add_patch(plt.Circle((rx, ry), params.robot_radius, color="tab:blue", alpha=0.4))
            ax.add_patch(plt.Circle((hx, hy), params.person_radius, color="tab:orange", alpha=0.4))
            ax.annotate(f"{t[k] - t[0]:.0f}s", (rx, ry), fontsize=7, xytext=(3, 3),
                        textcoords="offset points")  # fmt: skip
    goals = accepted_goals(log)
    if goals:
        goal = goals[-1]
        ax.plot(goal.x, goal.y, "*", color="tab:green", ms=16, label="person's goal")
    plan = log.series("global_path")
    if plan["t"].size:
        last = log.last("global_path")
        ax.plot(last.x, last.y, "--", color="tab:purple", lw=0.8, label="global path (robot)")
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("Guided run: trajectories and snapshots (dotted leash = slack)")
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_tension_speed(log: MissionLog, params: ModelParams, path: Path) -> Path:
    gt = log.series("sim_ground_truth", "person_vx", "person_vy", "tension", "mode")
    meas = log.series("leash_tension", "tension")
    t0 = gt["t"][0] if gt["t"].size else 0.0
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(11, 6), sharex=True)
    if meas["t"].size:
        a1.plot(meas["t"] - t0, meas["tension"], lw=0.6, color="tab:gray", label="load cell")
    a1.plot(gt["t"] - t0, gt["tension"], lw=1.2, color="tab:blue", label="true tension")
    a1.axhline(params.f_bar, color="tab:red", ls="--", label=f"F̄ = {params.f_bar:g} N")
    a1.set_ylabel("tension [N]")
    a1.legend(fontsize=8, loc="upper right")
    speed = np.hypot(gt["person_vx"], gt["person_vy"])
    a2.plot(gt["t"] - t0, speed, color="tab:orange")
    a2.set_ylabel("person speed [m/s]")
    a2.set_xlabel("time [s]")
    slack = gt["mode"] == SLACK
    for ax in (a1, a2):
        ax.fill_between(gt["t"] - t0, 0, 1, where=slack, transform=ax.get_xaxis_transform(),
                        color="tab:red", alpha=0.12, label="slack")  # fmt: skip
        ax.grid(alpha=0.3)
    a1.set_title("Leash tension and the person's speed (shaded: slack)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path

"""`python -m apps.run_lockstep --scenario S --seed N`: the whole guided mission in one process on
the simulated clock (every message still encoded and decoded): deterministic, faster than real
time, for batch evaluation. Leaves the same run folder as `make run-robot`."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from apps.stack import build_nodes, validate_sections
from apps.view import forward_lockstep, keep_view_open, start_view_process, stop_view_process
from domain.occupancy_map import OccupancyGrid
from domain.scenario import Scenario
from evaluation.mission import MissionNode
from evaluation.run_folder import (
    LOG_NAME,
    MCAP_NAME,
    RUNS_DIR,
    new_run_dir,
    summary_lines,
    write_report,
    write_run_info,
)
from runtime.cli import parser, run_main
from runtime.lcm_tools import DEFAULT_LCM_URL
from runtime.lockstep import LockstepRuntime
from runtime.services import SERVICES
from viz.mcap_export import export_mcap

PROGRESS_EVERY_S = 5.0  # simulated seconds between progress lines


@dataclass
class LockstepResult:
    outcome: str | None
    reason: str
    run_dir: Path
    metrics: dict
    wall_s: float
    sim_s: float


def run_mission(
    scenario: Scenario,
    seed: int,
    run_dir: Path,
    *,
    progress: Callable[[str], None] | None = None,
    view_lcm_url: str | None = None,
) -> LockstepResult:
    """`view_lcm_url`: also publish the drawn channels there, for a live view (apps.view)."""
    validate_sections(scenario)
    mission = MissionNode(scenario, peers=("sim", "perception", "planning", "control"))
    rt = LockstepRuntime([*build_nodes(scenario, seed), mission], record=True)
    if view_lcm_url is not None:
        forward_lockstep(rt, view_lcm_url)
    wall0 = time.perf_counter()
    done = lambda: mission.outcome is not None  # noqa: E731
    while not done():
        rt.run_for(PROGRESS_EVERY_S, stop=done)
        if progress is not None:
            for event in mission.take_events():
                progress(event)
            progress(mission.progress_line())
    rt.stop()
    wall = time.perf_counter() - wall0
    assert rt.recorded is not None
    rt.recorded = [m for m in rt.recorded if SERVICES[m[1]].logged]
    rt.write_log(run_dir / LOG_NAME)
    run_info = {
        "outcome": mission.outcome,
        "outcome_reason": mission.outcome_reason,
        "runtime": "lockstep",
        "seed": seed,
        "wall_time_s": wall,
        "realtime_factor": mission.progress.elapsed_s / wall if wall > 0 else None,
    }
    grid = OccupancyGrid.load(scenario.map_path)
    metrics = write_report(run_dir / LOG_NAME, run_dir, scenario.model, grid, run_info)
    return LockstepResult(
        mission.outcome, mission.outcome_reason, run_dir, metrics, wall, mission.progress.elapsed_s
    )


def main(argv: Sequence[str] | None) -> int:
    ap = parser("apps.run_lockstep", __doc__.splitlines()[0])
    ap.add_argument("--scenario", default="scenarios/paper_doorway/scenario.yaml")
    ap.add_argument("--seed", type=int, default=None)
    ap.add_argument("--runs-dir", default=str(RUNS_DIR))
    ap.add_argument("--view", action="store_true", help="watch the run in a browser (apps.view)")
    ap.add_argument("--lcm-url", default=DEFAULT_LCM_URL, help="LCM URL for --view [%(default)s]")
    ap.add_argument("--mcap", action="store_true", help="also write run.mcap (apps.export_mcap)")
    args = ap.parse_args(argv)
    scenario = Scenario.load(args.scenario)
    validate_sections(scenario)  # before a run folder is made for a mission that cannot start
    seed = scenario.seed if args.seed is None else args.seed
    run_dir = new_run_dir(scenario.name, seed, Path(args.runs_dir))
    write_run_info(run_dir, scenario, seed, "lockstep")
    print(f"lockstep mission {scenario.name} seed {seed} (simulated clock)", flush=True)
    view = None
    if args.view:
        view = start_view_process(args.lcm_url, scenario.path, run_dir / "view.log")
        print(f"view: {view[1]}", flush=True)
    try:
        result = run_mission(
            scenario, seed, run_dir, progress=lambda s: print(s, flush=True),
            view_lcm_url=args.lcm_url if args.view else None,
        )  # fmt: skip
    except BaseException:
        if view is not None:
            stop_view_process(view[0])
        raise
    print(
        f"{result.outcome}: {result.reason} "
        f"({result.sim_s:.1f} s simulated in {result.wall_s:.1f} s)"
    )
    if args.mcap:
        print(f"mcap: {export_mcap(run_dir / LOG_NAME, run_dir / MCAP_NAME, scenario.model).out}")
    for line in summary_lines(result.metrics):
        print(line)
    print(run_dir, flush=True)
    if view is not None:
        keep_view_open(*view)
    return 0 if result.metrics.get("success") else 1


if __name__ == "__main__":
    run_main(main)

"""The scenario suite (issue 11): every scenario of a folder x planner x person profile x seed,
each mission in the lockstep runtime in a fresh worker process, behind a progress bar. Prints
one markdown table (also bench/out/scenarios.md) and writes bench/out/scenarios.json: per
mission success, outcome, time to goal and its ratio to the plan's own estimate, collisions,
minimum clearances, slack episodes, local solve p95, recoveries and how far the model's 1 s
prediction of the person was off (the person profile's unpredictability); then the success rate per
planner and the time-ratio quantiles.

    python -m bench.scenarios [--scenarios-dir DIR] [--only NAME ...] [--seeds N]
        [--planner default|rigid|paper ...] [--profiles NAME ... | all]
        [--executor local|dask|ray] [--workers K] [--address ADDR]
"""

from __future__ import annotations

import json
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from bench.common import OUT_DIR, machine, write_json
from bench.executors import EXECUTORS, ExecutorUnavailable, make_executor
from bench.suite_job import PLANNERS, run_job
from domain.config import ConfigError
from domain.scenario import Scenario
from runtime.cli import UserError, parser, run_main
from scenarios import catalog
from sim.config import PERSON_PROFILES

COLUMNS = (
    ("scenario", "scenario"), ("planner", "planner"), ("profile", "profile"), ("seed", "seed"),
    ("success", "ok"), ("outcome", "outcome"), ("time_to_goal_s", "time [s]"),
    ("plan_estimate_s", "plan est. [s]"), ("time_ratio", "ratio"), ("collisions", "coll."),
    ("min_clear_robot_m", "clear robot [m]"), ("min_clear_person_m", "clear person [m]"),
    ("min_clear_leash_m", "clear leash [m]"), ("slack_episodes", "slack"),
    ("solve_p95_ms", "solve p95 [ms]"), ("recoveries", "recov."),
    ("person_pred_1s_m", "person pred. 1 s [m]"), ("wall_s", "wall [s]"),
)  # fmt: skip


class Progress:
    """A one-line progress bar on stderr: done/total, successes, elapsed and remaining time."""

    WIDTH = 30

    def __init__(self, total: int) -> None:
        self.total, self.done, self.ok = total, 0, 0
        self.t0 = time.perf_counter()

    def update(self, row: dict) -> None:
        self.done += 1
        self.ok += bool(row.get("success"))
        elapsed = time.perf_counter() - self.t0
        eta = elapsed / self.done * (self.total - self.done)
        filled = round(self.WIDTH * self.done / self.total)
        sys.stderr.write(
            f"\r[{'#' * filled}{'.' * (self.WIDTH - filled)}] {self.done}/{self.total} missions, "
            f"{self.ok} ok, {elapsed / 60:.1f} min, ~{eta / 60:.1f} min left "
            f"(last: {row['scenario']} {row['planner']} {row['profile']} s{row['seed']}: "
            f"{row.get('outcome')})\033[K"
        )
        if self.done == self.total:
            sys.stderr.write("\n")
        sys.stderr.flush()


def _cell(value: object) -> str:
    if isinstance(value, bool):
        return "yes" if value else "**no**"
    if isinstance(value, float):
        return "–" if math.isnan(value) else f"{value:.3g}" if abs(value) < 100 else f"{value:.0f}"
    return "–" if value is None else str(value)


def markdown_table(rows: list[dict]) -> str:
    head = "| " + " | ".join(title for _, title in COLUMNS) + " |"
    rule = "|" + "|".join("---" for _ in COLUMNS) + "|"
    body = ["| " + " | ".join(_cell(r.get(key)) for key, _ in COLUMNS) + " |" for r in rows]
    return "\n".join([head, rule, *body])


def summarize(rows: list[dict]) -> dict:
    """Success rate per planner (and per planner x profile), time-ratio quantiles per planner."""
    out: dict = {"per_planner": {}, "per_planner_profile": {}}
    for planner in dict.fromkeys(r["planner"] for r in rows):
        mine = [r for r in rows if r["planner"] == planner]
        ratios = np.array([r.get("time_ratio", math.nan) for r in mine], dtype=float)
        ratios = ratios[np.isfinite(ratios)]
        out["per_planner"][planner] = {
            "missions": len(mine),
            "successes": sum(bool(r["success"]) for r in mine),
            "success_rate": sum(bool(r["success"]) for r in mine) / len(mine),
            "collisions": sum(int(r.get("collisions", 0) or 0) for r in mine),
            "time_ratio_n": int(ratios.size),
            **{
                f"time_ratio_p{q}": float(np.percentile(ratios, q)) if ratios.size else math.nan
                for q in (50, 90, 100)
            },
        }
        for profile in dict.fromkeys(r["profile"] for r in mine):
            theirs = [r for r in mine if r["profile"] == profile]
            out["per_planner_profile"][f"{planner}/{profile}"] = sum(
                bool(r["success"]) for r in theirs
            ) / len(theirs)
    return out


def summary_markdown(summary: dict) -> str:
    lines = ["| planner | success | collisions | time ratio p50 / p90 / max (n) |",
             "|---|---|---|---|"]  # fmt: skip
    for planner, s in summary["per_planner"].items():
        lines.append(
            f"| {planner} | {s['successes']}/{s['missions']} ({100 * s['success_rate']:.0f} %) "
            f"| {s['collisions']} | {_cell(s['time_ratio_p50'])} / {_cell(s['time_ratio_p90'])} "
            f"/ {_cell(s['time_ratio_p100'])} ({s['time_ratio_n']}) |"
        )
    return "\n".join(lines)


def jobs_for(found: dict[str, Path], planners, profiles, seeds: int) -> list[dict]:
    jobs = []
    for name, path in found.items():
        try:
            timeout = Scenario.load(path).timeout_s
        except ConfigError as exc:
            raise UserError(str(exc)) from None
        for planner in planners:
            for profile in profiles:
                for seed in range(seeds):
                    jobs.append({"scenario": str(path.resolve()), "name": name,
                                 "planner": planner, "profile": profile, "seed": seed,
                                 "timeout_s": timeout})  # fmt: skip
    return jobs


def main(argv: Sequence[str] | None) -> int:
    ap = parser("bench.scenarios", __doc__.splitlines()[0])
    ap.add_argument("--scenarios-dir", type=Path, default=catalog.BUNDLED,
                    help="a folder of scenario folders [the bundled scenarios/]")  # fmt: skip
    ap.add_argument("--only", nargs="+", metavar="NAME", help="these scenarios only")
    ap.add_argument("--seeds", type=int, default=1, help="seeds 0..N-1 per combination [1]")
    ap.add_argument("--planner", nargs="+", choices=PLANNERS, default=["default"])
    ap.add_argument("--profiles", nargs="+", default=["default"],
                    help=f"person profiles, or all: {', '.join(PERSON_PROFILES)}")  # fmt: skip
    ap.add_argument("--executor", choices=EXECUTORS, default="local")
    ap.add_argument("--workers", type=int, default=2, help="missions at a time [2]")
    ap.add_argument("--address", default=None, help="dask scheduler / ray cluster address")
    args = ap.parse_args(argv)
    if args.seeds < 1 or args.workers < 1:
        raise UserError("--seeds and --workers must be at least 1")
    profiles = list(PERSON_PROFILES) if args.profiles == ["all"] else args.profiles
    unknown = [p for p in profiles if p not in PERSON_PROFILES]
    if unknown:
        raise UserError(
            f"unknown profile {', '.join(unknown)}; known: {', '.join(PERSON_PROFILES)}"
        )
    try:
        found = catalog.select(catalog.find(args.scenarios_dir), args.only)
    except catalog.CatalogError as exc:
        raise UserError(str(exc)) from None
    jobs = jobs_for(found, args.planner, profiles, args.seeds)
    load0 = machine()["load_avg_1min"]
    print(f"{len(jobs)} missions on {args.executor} x {args.workers} (load {load0:.2f})",
          flush=True)  # fmt: skip
    t0 = time.perf_counter()
    progress = Progress(len(jobs))
    rows = []
    OUT_DIR.mkdir(parents=True, exist_ok=True)
    stream = OUT_DIR / "scenarios.rows.jsonl"  # each row as it comes: a long run's partial result
    try:
        with (
            make_executor(args.executor, args.workers, args.address) as executor,
            stream.open("w") as rows_file,
        ):
            for row in executor.run(run_job, jobs):
                rows.append(row)
                rows_file.write(json.dumps(row) + "\n")
                rows_file.flush()
                progress.update(row)
    except (ExecutorUnavailable, ValueError) as exc:
        raise UserError(str(exc)) from None
    wall = time.perf_counter() - t0
    order = {j["scenario"]: i for i, j in enumerate(jobs)}
    rows.sort(key=lambda r: (order[r["scenario"]], r["planner"], r["profile"], r["seed"]))
    for r in rows:
        r["scenario"] = r.pop("name")
    summary = summarize(rows)
    table = markdown_table(rows)
    text = (f"{table}\n\n{summary_markdown(summary)}\n\n{len(rows)} missions in {wall / 60:.1f} "
            f"min on {args.executor} x {args.workers}, load {load0:.2f} at the start, "
            f"{machine()['load_avg_1min']:.2f} at the end")  # fmt: skip
    print(text)
    (OUT_DIR / "scenarios.md").write_text(text + "\n")
    write_json("scenarios", {
        "command": " ".join(["python -m bench.scenarios", *(argv or sys.argv[1:])]),
        "executor": args.executor, "workers": args.workers, "wall_s": wall,
        "load_avg_1min_start": load0, "summary": summary, "runs": rows,
    })  # fmt: skip
    return 0


if __name__ == "__main__":
    run_main(main)

"""Real-data check of the mapping pipeline (issues 4, 14): run `mapping.slam` on CARMEN
logs, score each trajectory with the Kümmerle et al. (2009) relations metric beside the
published figures for that log (the reference table of the data README next to the logs) and
the raw odometry, measure the time per scan, and check the map for doubled walls
(`mapping.consistency`), the one check a log without relations allows: in the whole map
(`double_wall_share`: misalignment and structure alike) and between visits of the log 60 s or
more apart (`offset_wall_share`: a wall seen again parallel and 0.1-0.5 m off, misalignment).

    python -m bench.slam [--log PATH [--relations PATH]] [--max-scans N] [--map-out DIR]
        [--front-end-row]

Without `--log`: every shared log (Intel, ACES, MIT CSAIL). A log's relations default to
NAME.relations beside it; without them only the map consistency is reported. Writes
bench/out/slam_NAME.json per log.
"""

from __future__ import annotations

import dataclasses
import re
import time
from collections.abc import Sequence
from pathlib import Path

from bench.common import machine, print_table, write_json
from mapping.carmen import load_clf, load_relations, relations_error
from mapping.consistency import double_wall_share, offset_wall_share
from mapping.slam import (
    MappingConfig,
    build_trajectory,
    records_from_ranges,
    render_map,
    render_visits,
    write_trajectory,
)
from runtime.cli import ProgressLine, UserError, parser, run_main

ROOT = Path(__file__).resolve().parents[1]
LIDAR = ROOT.parent / "shared" / "data" / "real" / "lidar"
DEFAULT_LOGS = ("intel.clf.bz2", "aces.clf.bz2", "mit-csail.clf.bz2")


def log_name(path: Path) -> str:
    """intel.clf.bz2 -> intel."""
    return path.name.split(".")[0]


def published_rows(log: Path) -> list[dict]:
    """The published translational errors of this log from the reference table of the data
    README (in the log's folder or its parent): one row per method, none when not listed."""
    for readme in (log.parent / "README.md", log.parent.parent / "README.md"):
        if readme.is_file():
            break
    else:
        return []
    lines = readme.read_text().splitlines()
    head = next((ln for ln in lines if ln.startswith("| log |")), None)
    if head is None:
        return []
    methods = [c.strip() for c in head.strip("|").split("|")[1:]]
    rows = []
    for ln in lines:
        cells = [c.strip() for c in ln.strip().strip("|").split("|")]
        if len(cells) != len(methods) + 1 or cells[0].lower() != log_name(log).lower():
            continue
        for method, cell in zip(methods, cells[1:], strict=True):
            m = re.fullmatch(r"([\d.]+)\s*±\s*([\d.]+)", cell)
            if m:
                rows.append(
                    {
                        "method": f"published: {method}",
                        "trans_mean_m": float(m[1]),
                        "trans_std_m": float(m[2]),
                    }
                )
    return rows


def _row(method: str, err: dict | None, extra: dict | None = None) -> dict:
    row: dict = {"method": method}
    if err is not None:
        row["relations"] = f"{err['relations_used']}/{err['relations_total']}"
        if err["relations_used"]:
            row["trans_m"] = f"{err['trans_mean_m']:.4f} ± {err['trans_std_m']:.4f}"
            row["rot_deg"] = f"{err['rot_mean_deg']:.2f} ± {err['rot_std_deg']:.2f}"
    row.update(extra or {})
    return row


def run_log(
    log_path: Path,
    relations_path: Path | None,
    max_scans: int | None,
    map_out: Path | None,
    front_end_row: bool,
) -> dict:
    """Map one log (with and, if asked, without loop closure), print its table, write its
    JSON; returns the results."""
    name = log_name(log_path)
    t0 = time.perf_counter()
    cfg = MappingConfig()
    odometry = load_clf(log_path, max_scans=max_scans)
    records = records_from_ranges(
        odometry.times,
        odometry.ranges,
        odometry.angle_min,
        odometry.angle_increment,
        odometry.odometry,
        cfg,
    )
    relations = load_relations(relations_path) if relations_path is not None else None
    print(f"{log_path.name}: {len(records)} scans, read in {time.perf_counter() - t0:.1f} s")
    results: dict = {
        "log": str(log_path),
        "scans": len(records),
        "load_avg_1min_start": machine()["load_avg_1min"],  # `machine` has the one at the end
        "runs": [],
    }
    rows = []
    if relations is not None:
        odo = relations_error(odometry.times, odometry.odometry, relations)
        results["odometry"] = odo
        rows.append(_row("raw odometry", odo))
    runs = [("ours: scan-to-map + verified closures", cfg)]
    if front_end_row:
        runs.append(("ours: no loop closure", dataclasses.replace(cfg, loop_closure=False)))
    full = None
    for method, c in runs:
        res = build_trajectory(records, c, progress=ProgressLine(f"{name}: {method}", unit="scans"))
        grid = render_map(records, res.poses, c, name=name)
        doubled = double_wall_share(grid)
        visits, spans = render_visits(records, res.poses, c)
        offset = offset_wall_share(visits, spans)
        err = relations_error(res.times, res.poses, relations) if relations else None
        per_scan_ms = 1e3 * res.seconds / len(records)
        rows.append(
            _row(
                method,
                err,
                {
                    "ms/scan": f"{per_scan_ms:.1f}",
                    "total_s": f"{res.seconds:.0f}",
                    "closures": f"{res.closures - res.dropped_closures}",
                    "double_walls": f"{100 * doubled:.2f} %",
                    "offset_walls": f"{100 * offset.share:.2f} %",
                },
            )
        )
        results["runs"].append(
            {
                "method": method,
                **(err or {}),
                "seconds": res.seconds,
                "ms_per_scan": per_scan_ms,
                "closures": res.closures,
                "dropped_closures": res.dropped_closures,
                "closure_checks": res.closure_checks,
                "rescued": res.rescued,
                "double_wall_share": doubled,
                "offset_wall_share": offset.share,
                "offset_walls": {
                    "visits": len(visits),
                    "pairs": offset.pairs,
                    "compared": offset.compared,
                    "flagged": offset.flagged,
                    "coincident": offset.coincident,
                    "seen_through": offset.seen_through,
                },
            }
        )
        full = full or (res, grid)
    published = published_rows(log_path)
    results["published"] = published
    for p in published:
        rows.append(
            {"method": p["method"], "trans_m": f"{p['trans_mean_m']:.4f} ± {p['trans_std_m']:.4f}"}
        )
    if relations is not None and not published:
        rows.append({"method": "(no published figures for this log in the data README)"})
    print_table(
        f"{log_path.name} ({len(records)} scans): Kümmerle relations metric, runtime, map check",
        rows,
        ["method", "relations", "trans_m", "rot_deg", "ms/scan", "total_s", "closures",
         "double_walls", "offset_walls"],
    )  # fmt: skip
    if map_out is not None and full is not None:
        res, grid = full
        path = grid.save(map_out / name / "map.yaml")
        write_trajectory(map_out / name / "trajectory.csv", res)
        print(f"wrote {path} and {map_out / name / 'trajectory.csv'}")
    write_json(f"slam_{name}", results)
    return results


def main(argv: Sequence[str] | None = None) -> int:
    ap = parser("bench.slam", __doc__.splitlines()[0])
    ap.add_argument("--log", type=Path, default=None, help="CARMEN .clf / .clf.bz2 [all shared]")
    ap.add_argument("--relations", type=Path, default=None, help="[LOG's NAME.relations]")
    ap.add_argument("--max-scans", type=int, default=None, help="first N scans only")
    ap.add_argument("--map-out", type=Path, default=None, help="also write DIR/NAME/map.yaml")
    ap.add_argument("--front-end-row", action="store_true", help="also run without loop closure")
    args = ap.parse_args(argv)
    if args.max_scans is not None and args.max_scans < 2:
        raise UserError("--max-scans must be at least 2")
    if args.relations is not None and args.log is None:
        raise UserError("--relations needs --log")
    logs = [args.log] if args.log is not None else [LIDAR / n for n in DEFAULT_LOGS]
    for log in logs:
        if not log.is_file():
            raise UserError(f"{log}: no such file")
        rel = args.relations
        if rel is None and log.with_name(f"{log_name(log)}.relations").is_file():
            rel = log.with_name(f"{log_name(log)}.relations")
        run_log(log, rel, args.max_scans, args.map_out, args.front_end_row)
    return 0


if __name__ == "__main__":
    run_main(main)

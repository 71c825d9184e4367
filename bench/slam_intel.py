"""Real-data check of the mapping pipeline (issue 4): run `mapping.slam` on a CARMEN log
(default the Intel Research Lab log) and score the trajectory with the Kümmerle et al. (2009)
relations metric, beside the published figures and the raw odometry.

    python -m bench.slam_intel [--log PATH] [--relations PATH] [--max-scans N] [--map-out DIR]

Any log + relations pair of that benchmark works (`.clf` or `.clf.bz2`).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from pathlib import Path

from bench.common import print_table, write_json
from mapping.carmen import load_clf, load_relations, relations_error
from mapping.slam import (
    MappingConfig,
    Progress,
    build_trajectory,
    records_from_ranges,
    render_map,
    write_trajectory,
)
from runtime.cli import UserError, parser, run_main

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_LOG = ROOT.parent / "shared" / "data" / "real" / "lidar" / "intel.clf.bz2"
DEFAULT_RELATIONS = DEFAULT_LOG.with_name("intel.relations")

# Kümmerle et al. 2009, Table (Intel, absolute errors, mean ± std); Hess et al. 2016 for
# Cartographer (translation 0.0229 ± 0.0239 m, rotation 0.453 ± 1.335 deg).
PUBLISHED = [
    ("scan matching (Kümmerle 2009)", 0.220, 0.296, 1.7, 4.8),
    ("RBPF / GMapping (Kümmerle 2009)", 0.070, 0.083, 3.0, 5.3),
    ("graph mapping (Kümmerle 2009)", 0.031, 0.026, 1.3, 4.7),
    ("Cartographer (Hess 2016)", 0.0229, 0.0239, 0.453, 1.335),
]


def _row(method: str, err: dict, seconds: float | None = None) -> dict:
    row = {"method": method, "relations": f"{err['relations_used']}/{err['relations_total']}"}
    if err["relations_used"]:
        row.update(
            trans_m=f"{err['trans_mean_m']:.3f} ± {err['trans_std_m']:.3f}",
            rot_deg=f"{err['rot_mean_deg']:.2f} ± {err['rot_std_deg']:.2f}",
        )
    if seconds is not None:
        row["time_s"] = round(seconds, 1)
    return row


def main(argv: Sequence[str] | None = None) -> int:
    ap = parser("bench.slam_intel", __doc__.splitlines()[0])
    ap.add_argument("--log", type=Path, default=DEFAULT_LOG, help="CARMEN .clf / .clf.bz2")
    ap.add_argument("--relations", type=Path, default=DEFAULT_RELATIONS)
    ap.add_argument("--max-scans", type=int, default=None, help="first N scans only")
    ap.add_argument("--map-out", type=Path, default=None, help="also write map + trajectory here")
    ap.add_argument(
        "--no-front-end-row", action="store_true", help="skip the run without loop closure"
    )
    args = ap.parse_args(argv)
    if args.max_scans is not None and args.max_scans < 2:
        raise UserError("--max-scans must be at least 2")
    t0 = time.perf_counter()
    log = load_clf(args.log, max_scans=args.max_scans)
    relations = load_relations(args.relations)
    load_s = time.perf_counter() - t0
    print(f"{args.log.name}: {len(log)} scans ({log.skipped_lines} bad lines) in {load_s:.1f} s")

    cfg = MappingConfig()
    records = records_from_ranges(
        log.times, log.ranges, log.angle_min, log.angle_increment, log.odometry, cfg
    )
    rows = [_row("raw odometry", relations_error(log.times, log.odometry, relations))]
    results: dict = {"log": str(args.log), "scans": len(log), "rows": []}
    runs = [("ours: scan-to-map + pose graph", cfg)]
    if not args.no_front_end_row:
        runs.append(
            ("ours: scan-to-map, no loop closure", dataclasses.replace(cfg, loop_closure=False))
        )
    full = None
    for name, c in runs:
        res = build_trajectory(records, c, progress=Progress(name))
        err = relations_error(res.times, res.poses, relations)
        rows.append(_row(name, err, res.seconds))
        results["rows"].append(
            {"method": name, **err, "seconds": res.seconds, "closures": res.closures}
        )
        full = full or res
    for name, tm, ts, rm, rs in PUBLISHED:
        rows.append(
            {"method": name, "trans_m": f"{tm:.3f} ± {ts:.3f}", "rot_deg": f"{rm:.2f} ± {rs:.2f}"}
        )
    results["odometry"] = relations_error(log.times, log.odometry, relations)
    results["published"] = [
        {"method": n, "trans_mean_m": tm, "trans_std_m": ts, "rot_mean_deg": rm, "rot_std_deg": rs}
        for n, tm, ts, rm, rs in PUBLISHED
    ]
    print_table(
        f"Kümmerle relations metric on {args.log.name} ({len(log)} scans)",
        rows,
        ["method", "relations", "trans_m", "rot_deg", "time_s"],
    )
    if args.map_out is not None and full is not None:
        grid = render_map(records, full.poses, cfg, name=args.log.name.split(".")[0])
        path = grid.save(args.map_out / "map.yaml")
        write_trajectory(args.map_out / "trajectory.csv", full)
        print(f"wrote {path} and {args.map_out / 'trajectory.csv'}")
    write_json("slam_intel", results)
    return 0


if __name__ == "__main__":
    run_main(main)

"""Build a ROS map_server map (PGM + YAML) and the estimated trajectory (CSV) from a CARMEN
`.clf` / `.clf.bz2` log or an LCM log of a run (`lidar_scan` + `state_estimator`), by
incremental scan matching with loop closure (`mapping.slam`).

    python -m apps.build_map INPUT --out DIR/map.yaml [--trajectory PATH] [--resolution M]
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path

from mapping.carmen import load_clf
from mapping.slam import (
    MappingConfig,
    Progress,
    build_trajectory,
    records_from_lcm_log,
    records_from_ranges,
    render_map,
    write_trajectory,
)
from runtime.cli import UserError, parser, run_main


def _is_carmen(path: Path) -> bool:
    return path.name.endswith((".clf", ".clf.bz2"))


def main(argv: Sequence[str] | None = None) -> int:
    ap = parser("build_map", __doc__.splitlines()[0])
    ap.add_argument("input", type=Path, help="CARMEN .clf/.clf.bz2 or LCM log")
    ap.add_argument("--out", type=Path, required=True, help="map YAML to write (PGM beside it)")
    ap.add_argument("--trajectory", type=Path, default=None, help="CSV [default: OUT's stem.csv]")
    ap.add_argument("--resolution", type=float, default=0.05, help="cell size [m] [%(default)s]")
    ap.add_argument("--max-scans", type=int, default=None, help="first N scans only")
    ap.add_argument("--no-loop-closure", action="store_true", help="scan-to-map matching only")
    args = ap.parse_args(argv)
    if not args.input.is_file():
        raise UserError(f"{args.input}: no such file")
    if args.out.suffix not in (".yaml", ".yml"):
        raise UserError(f"--out {args.out}: expected a .yaml path")
    if not 0.005 <= args.resolution <= 1.0:
        raise UserError("--resolution must be within [0.005, 1] m")
    if args.max_scans is not None and args.max_scans < 2:
        raise UserError("--max-scans must be at least 2")
    cfg = dataclasses.replace(
        MappingConfig(), resolution=args.resolution, loop_closure=not args.no_loop_closure
    )
    if _is_carmen(args.input):
        log = load_clf(args.input, max_scans=args.max_scans)
        records = records_from_ranges(
            log.times, log.ranges, log.angle_min, log.angle_increment, log.odometry, cfg
        )
    else:
        records = records_from_lcm_log(args.input, cfg)[: args.max_scans]
    result = build_trajectory(records, cfg, progress=Progress(args.input.name))
    grid = render_map(records, result.poses, cfg, name=args.out.stem)
    try:
        yaml_path = grid.save(args.out)
        traj = write_trajectory(args.trajectory or args.out.with_suffix(".csv"), result)
    except OSError as exc:
        raise UserError(f"cannot write the map: {exc}") from None
    print(
        f"{len(records)} scans in {result.seconds:.1f} s, {result.closures} loop closures, "
        f"{result.rescued} rescued matches; wrote {yaml_path}, {yaml_path.with_suffix('.pgm')}, "
        f"{traj}"
    )
    return 0


if __name__ == "__main__":
    run_main(main)

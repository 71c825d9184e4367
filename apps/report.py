"""`python -m apps.report RUN_DIR_OR_LOG [--scenario S] [--out DIR]`: (re)generate metrics.json
and the plots of a run from its LCM log alone (any log with the stack's channels)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from domain.model import ModelParams
from domain.occupancy_map import OccupancyGrid
from domain.scenario import Scenario
from evaluation.run_folder import log_path_of, summary_lines, write_report
from runtime.cli import parser, run_main


def main(argv: Sequence[str] | None) -> int:
    ap = parser("apps.report", __doc__.splitlines()[0])
    ap.add_argument("run", help="a run folder (with run.lcmlog) or an LCM log file")
    ap.add_argument("--scenario", help="scenario YAML for the model and map (optional)")
    ap.add_argument("--out", help="output folder (default: the run folder / the log's folder)")
    args = ap.parse_args(argv)
    log_path = log_path_of(args.run)
    out = Path(args.out) if args.out else log_path.parent
    out.mkdir(parents=True, exist_ok=True)
    params, grid = ModelParams(), None
    if args.scenario:
        scenario = Scenario.load(args.scenario)
        params, grid = scenario.model, OccupancyGrid.load(scenario.map_path)
    metrics = write_report(log_path, out, params, grid)
    for line in summary_lines(metrics):
        print(line)
    print(out)
    return 0


if __name__ == "__main__":
    run_main(main)

"""`python -m apps.export_mcap RUN_DIR_OR_LOG [--out FILE] [--scenario S]`: convert a run's LCM
log to MCAP with Foxglove's well-known schemas (open it in Foxglove, or read it with any MCAP
tool). The topics are listed in `viz.mcap_export`."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from domain.model import ModelParams
from domain.scenario import Scenario
from evaluation.run_folder import MCAP_NAME, log_path_of
from runtime.cli import parser, run_main
from viz.mcap_export import export_mcap


def main(argv: Sequence[str] | None) -> int:
    ap = parser("apps.export_mcap", __doc__.splitlines()[0])
    ap.add_argument("run", help="a run folder (with run.lcmlog) or an LCM log file")
    ap.add_argument("--out", help=f"MCAP file to write (default: {MCAP_NAME} beside the log)")
    ap.add_argument("--scenario", help="scenario YAML for the footprint sizes (optional)")
    args = ap.parse_args(argv)
    log_path = log_path_of(args.run)
    out = Path(args.out) if args.out else log_path.parent / MCAP_NAME
    params = Scenario.load(args.scenario).model if args.scenario else ModelParams()
    summary = export_mcap(log_path, out, params)
    skipped = f" ({summary.skipped_events} events skipped)" if summary.skipped_events else ""
    print(
        f"{sum(summary.channel_messages.values())} LCM messages on "
        f"{len(summary.channel_messages)} channels -> {sum(summary.topic_messages.values())} "
        f"MCAP messages on {len(summary.topic_messages)} topics{skipped}"
    )
    print(out)
    return 0


if __name__ == "__main__":
    run_main(main)

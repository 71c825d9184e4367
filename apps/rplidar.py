"""`python -m apps.rplidar --port DEV [--baud 115200] [--lcm-url URL]`: the RPLIDAR driver
process (`drivers.rplidar`), publishing `lidar_scan` like the sim."""

from __future__ import annotations

from collections.abc import Sequence

from drivers.cli import driver_config, driver_parser, run_driver
from drivers.config import RplidarConfig
from drivers.rplidar import RplidarNode
from runtime.cli import run_main


def main(argv: Sequence[str] | None) -> int:
    ap = driver_parser("apps.rplidar", "RPLIDAR driver: publishes lidar_scan like the sim")
    ap.add_argument("--port", help="serial device, e.g. /dev/ttyUSB0")
    ap.add_argument("--baud", type=int, help="[bit/s], default 115200")
    args = ap.parse_args(argv)
    cfg = driver_config(args, "rplidar", RplidarConfig, port=args.port, baud=args.baud)
    return run_driver(RplidarNode(cfg), args)


if __name__ == "__main__":
    run_main(main)

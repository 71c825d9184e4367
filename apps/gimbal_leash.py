"""`python -m apps.gimbal_leash --port DEV [--baud 115200] [--lcm-url URL]`: the gimbal and
leash load-cell driver (`drivers.gimbal_leash`); `--calibrate --load N` measures the load
cell's tare and scale and prints the hardware file's `tension:` block."""

from __future__ import annotations

from collections.abc import Sequence

from drivers.cli import driver_config, driver_parser, run_driver
from drivers.config import GimbalLeashConfig
from drivers.gimbal_leash import GimbalLeashNode, calibrate
from runtime.cli import run_main


def main(argv: Sequence[str] | None) -> int:
    ap = driver_parser("apps.gimbal_leash", "gimbal + leash load-cell driver")
    ap.add_argument("--port", help="serial device, e.g. /dev/ttyACM0")
    ap.add_argument("--baud", type=int, help="[bit/s], default 115200")
    ap.add_argument("--calibrate", action="store_true", help="two-point load-cell calibration")
    ap.add_argument("--load", type=float, default=None, help="the known calibration load [N]")
    args = ap.parse_args(argv)
    cfg = driver_config(args, "gimbal_leash", GimbalLeashConfig, port=args.port, baud=args.baud)
    if args.calibrate:
        if args.load is None:
            ap.error("--calibrate needs --load N (a known force, e.g. 49.0 for a 5 kg mass)")
        cal = calibrate(cfg, args.load, input)
        print("gimbal_leash:")
        print(f"  tension: {{offset_counts: {cal.offset_counts:.1f}, "
              f"newtons_per_count: {cal.newtons_per_count:.6g}}}")  # fmt: skip
        return 0
    return run_driver(GimbalLeashNode(cfg), args)


if __name__ == "__main__":
    run_main(main)

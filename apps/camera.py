"""`python -m apps.camera --source SRC --intrinsics FILE [--lcm-url URL]`: the depth-camera
driver (`drivers.camera`), publishing `depth_image` like the sim. SRC is `openni2[:N]`, a V4L2
device `/dev/videoN`, a folder of 16-bit PNGs or a video file."""

from __future__ import annotations

from collections.abc import Sequence

from drivers.camera import CameraNode
from drivers.cli import driver_config, driver_parser, run_driver
from drivers.config import CameraConfig
from runtime.cli import run_main


def main(argv: Sequence[str] | None) -> int:
    ap = driver_parser("apps.camera", "depth-camera driver: publishes depth_image like the sim")
    ap.add_argument("--source", help="openni2[:N], /dev/videoN, a PNG folder or a video file")
    ap.add_argument("--intrinsics", help="OpenCV YAML/XML (or OpenNI XML) calibration file")
    ap.add_argument("--rate", type=float, help="frames per second [Hz], default 15")
    args = ap.parse_args(argv)
    cfg = driver_config(
        args, "camera", CameraConfig, source=args.source, intrinsics=args.intrinsics,
        rate_hz=args.rate,
    )  # fmt: skip
    return run_driver(CameraNode.from_config(cfg), args)


if __name__ == "__main__":
    run_main(main)

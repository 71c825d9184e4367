"""Run the person detector on a 16-bit depth PNG and print the detections as JSON
(issue 4): `python -m apps.detect_people DEPTH.png --fx 525 --fy 525 --cx 319.5 --cy 239.5
[--floor A B C D | --camera-height H] [--depth-scale 0.001]`.

The floor is the plane A x + B y + C z + D = 0 in the camera frame (x right, y down, z forward),
or a level camera at height H, or (neither given) a RANSAC fit of the frame's floor. Each
detection gives the body axis at half height in the camera frame, the height, and the floor
position (forward, left) under the camera.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

from perception.person_detection import (
    CameraIntrinsics,
    FloorFrame,
    PersonDetector,
    cut_edges,
    decode_depth_png,
    fit_floor,
)
from runtime.cli import UserError, parser, run_main


def main(argv: Sequence[str] | None) -> int:
    ap = parser("detect_people", "Detect people in a 16-bit depth PNG; print JSON.")
    ap.add_argument("depth", type=Path, help="16-bit single-channel depth PNG")
    ap.add_argument("--fx", type=float, required=True, help="focal length x [px]")
    ap.add_argument("--fy", type=float, required=True, help="focal length y [px]")
    ap.add_argument("--cx", type=float, required=True, help="principal point x [px]")
    ap.add_argument("--cy", type=float, required=True, help="principal point y [px]")
    ap.add_argument("--depth-scale", type=float, default=0.001, help="[m/unit] (%(default)s)")
    floor = ap.add_mutually_exclusive_group()
    floor.add_argument("--floor", type=float, nargs=4, metavar=("A", "B", "C", "D"))
    floor.add_argument("--camera-height", type=float, help="level camera this high [m]")
    args = ap.parse_args(argv)
    try:
        data = args.depth.read_bytes()
    except OSError as exc:
        raise UserError(f"{args.depth}: cannot read: {exc.strerror}") from None
    depth = decode_depth_png(data)
    if depth is None:
        raise UserError(f"{args.depth}: not a single-channel PNG image")
    try:
        camera = CameraIntrinsics(
            depth.shape[1], depth.shape[0], args.fx, args.fy, args.cx, args.cy, args.depth_scale
        )
        if args.floor is not None:
            frame = FloorFrame.from_plane(*args.floor)
        elif args.camera_height is not None:
            if not args.camera_height > 0:
                raise ValueError("--camera-height must be positive")
            frame = FloorFrame.level(args.camera_height)
        else:
            fitted = fit_floor(depth, camera)
            if fitted is None:
                raise ValueError("no floor plane found; give --floor or --camera-height")
            frame = fitted
    except ValueError as exc:
        raise UserError(str(exc)) from None
    result = PersonDetector().detect(depth, camera, frame)
    if not result.ok:
        raise UserError(f"{args.depth}: {result.status}")
    people = [
        {
            "position_camera": [round(float(v), 3) for v in d.camera_xyz],
            "height": round(float(d.height), 3),
            "floor_xy": [round(float(d.x), 3), round(float(d.y), 3)],
            "visible_area": round(float(d.area), 3),
            "width": round(float(d.width), 3),
            "cut": cut_edges(d.cut),  # image edges (or "occluded") cutting the visible body
        }
        for d in result.detections
    ]
    print(json.dumps({"file": str(args.depth), "count": len(people), "people": people}))
    return 0


if __name__ == "__main__":
    run_main(main)

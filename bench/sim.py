"""Sim speed (issue 3): physics tick, lidar scan and depth frame times against their targets
(<= 1 ms per 360-beam scan, <= 5 ms per 320x240 frame), and the real-time factor of the sim
node alone in the lockstep runtime, on `paper_doorway`.

    python -m bench.sim [--repeats N] [--seconds S]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from bench.common import print_table, stats_ms, time_calls, write_json
from domain.scenario import Scenario
from runtime.lockstep import LockstepRuntime
from sim.node import SimNode
from sim.robot import Command, gamepad_from_command
from sim.world import World
from tests.sim.common import Commander

SCENARIO = "scenarios/paper_doorway"


def main() -> None:
    ap = argparse.ArgumentParser(prog="bench.sim", description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=200, help="timed calls per figure")
    ap.add_argument("--seconds", type=float, default=20.0, help="lockstep run length [s]")
    args = ap.parse_args()
    scenario = Scenario.load(SCENARIO)
    world = World.from_scenario(scenario, seed=0)
    cmd = Command(0.6, 0.0, 0.2)
    world.set_command(cmd)
    pose = world.camera_pose()
    px, py = world.person_xy
    person = (px, py, world.cfg.person.body_radius, world.cfg.person.height)
    depth = world.camera.render(pose, person)
    rng = np.random.default_rng(0)
    frame, _ = world.depth_image()
    cases = [
        ("physics tick (2 ms)", lambda: world.step(0.002), None),
        ("lidar scan 360 beams", world.lidar_ranges, 1.0),
        ("depth render 320x240", lambda: world.camera.render(pose, person), None),
        ("depth noise + uint16", lambda: world.camera.sense(depth, rng), None),
        ("depth frame (render+noise)", lambda: world.depth_image(), 5.0),
        ("png encode", lambda: world.camera.encode_png(frame), None),
        ("gamepad encode", lambda: gamepad_from_command(cmd).encode(), None),
    ]
    rows = []
    for name, fn, target in cases:
        s = stats_ms(time_calls(fn, args.repeats))
        ok = "" if target is None else ("yes" if s["p50_ms"] <= target else "NO")
        rows.append({"case": name, **s, "target_ms": target or "", "met_p50": ok})
    sim = SimNode.from_scenario(scenario, seed=0)
    rt = LockstepRuntime([sim, Commander(lambda t: Command(0.5, 0.0, 0.3 * math.sin(t)))])
    t0 = time.perf_counter()
    rt.run_for(args.seconds)
    wall = time.perf_counter() - t0
    rtf = args.seconds / wall
    rows.append(
        {
            "case": f"lockstep sim node, {args.seconds:.0f} s",
            "mean_ms": wall * 1e3,
            "target_ms": "",
            "met_p50": f"RTF {rtf:.1f}x",
        }
    )
    columns = ["case", "n", "p50_ms", "p95_ms", "max_ms", "mean_ms", "target_ms", "met_p50"]
    print_table("sim speed", rows, columns)
    write_json("sim", {"rows": rows, "lockstep_real_time_factor": rtf})


if __name__ == "__main__":
    main()

"""Excitation run for identification (the paper's section V-A, issue 7): an "operator" walks the
robot with a taut leash at random, like the paper's operator did, while the run is recorded as an
LCM log through the lockstep runtime.

The operator holds random commands (forward 0.3..0.8 m/s, lateral -0.15..0.15 m/s, yaw rate
-0.6..0.6 rad/s) for 1.5..3 s each and, as a person with eyes would, steers back toward the room
centre when the pair gets near a wall. It reads `sim_ground_truth` for that; it is a test
harness, not part of the stack.

    python -m sim.excitation --scenario scenarios/open_room --seconds 180 --out run.lcmlog
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from domain.occupancy_map import OccupancyGrid
from domain.scenario import Scenario
from domain.se2 import wrap_angle
from lcmtypes.sim_ground_truth_lcmt import sim_ground_truth_lcmt
from runtime.cli import parser, run_main
from runtime.lockstep import LockstepRuntime
from runtime.node import Node
from sim.config import SimConfig
from sim.node import SimNode
from sim.robot import Command, gamepad_from_command
from sim.world import World

TURN_BACK_MARGIN = 2.2  # steer toward the centre when the robot is this close to a wall [m]


class Operator(Node):
    """Publishes `interface` at 100 Hz: random taut-leash walking kept inside the room."""

    def __init__(self, scenario: Scenario, seed: int) -> None:
        super().__init__("control")
        self.rng = np.random.default_rng(seed + 1000)
        self.truth: sim_ground_truth_lcmt | None = None
        self.hold_until = 0.0
        self.cmd = Command()
        self.subscribe("sim_ground_truth", self.on_truth)
        self.every(100.0, self.send, name="send")
        self.grid = OccupancyGrid.load(scenario.map_path)
        free = np.argwhere(~self.grid.occupied)
        cx, cy = self.grid.cell_center(free[:, 0].mean(), free[:, 1].mean())
        self.centre = (float(cx), float(cy))  # of the free space [m]

    def on_truth(self, msg: sim_ground_truth_lcmt) -> None:
        self.truth = msg

    def send(self) -> None:
        t = self.now()
        if t >= self.hold_until:
            r = self.rng
            self.cmd = Command(r.uniform(0.3, 0.8), r.uniform(-0.15, 0.15), r.uniform(-0.6, 0.6))
            self.hold_until = t + r.uniform(1.5, 3.0)
        cmd = self.cmd
        g = self.truth
        if g is not None:
            ahead = float(
                self.grid.distance_at(
                    g.robot_x + 0.8 * math.cos(g.robot_theta),
                    g.robot_y + 0.8 * math.sin(g.robot_theta),
                )
            )
            if ahead < TURN_BACK_MARGIN:
                home = math.atan2(self.centre[1] - g.robot_y, self.centre[0] - g.robot_x)
                turn = max(-0.8, min(0.8, 1.5 * wrap_angle(home - g.robot_theta)))
                cmd = Command(min(cmd.vx, 0.5), cmd.vy, turn)
        self.publish("interface", gamepad_from_command(cmd))


def record_excitation(
    scenario: Scenario, *, seed: int, seconds: float, out: Path, cfg: SimConfig | None = None
) -> Path:
    """Run sim + operator in lockstep for `seconds` and write the LCM log to `out`; `cfg`
    overrides the scenario's sim section (e.g. fewer camera frames for a quick test)."""
    sim = SimNode(World.from_scenario(scenario, seed=seed, cfg=cfg))
    rt = LockstepRuntime([sim, Operator(scenario, seed)], record=True)
    rt.run_for(seconds)
    rt.stop()
    out.parent.mkdir(parents=True, exist_ok=True)
    rt.write_log(out)
    return out


def main(argv: Sequence[str] | None) -> int:
    ap = parser("sim.excitation", "record a random taut-leash walk for identification")
    ap.add_argument("--scenario", default="scenarios/open_room", help="scenario [%(default)s]")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--seconds", type=float, default=180.0, help="run length [s]")
    ap.add_argument("--out", required=True, help="LCM log to write")
    args = ap.parse_args(argv)
    path = record_excitation(
        Scenario.load(args.scenario), seed=args.seed, seconds=args.seconds, out=Path(args.out)
    )
    print(path)
    return 0


if __name__ == "__main__":
    run_main(main)

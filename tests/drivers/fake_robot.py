"""A stand-in for the real robot and its serial sensors, for the `--real-robot` launcher test:
the sim's world publishes `state_estimator` and follows `interface` (what the Mini Cheetah
does), a fake RPLIDAR on a pty streams revolutions cast by the sim's ray caster from the
world's robot pose, and a fake gimbal/leash board on a pty reports the world's leash tension
as load-cell counts. The depth camera is the folder of real Kinect frames (no fake here).

    python -m tests.drivers.fake_robot --scenario S --lcm-url U --lidar LINK --board LINK
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from domain.scenario import Scenario
from lcmtypes.gamepad_lcmt import gamepad_lcmt
from runtime.node import Node
from runtime.process import ProcessRuntime
from sim.robot import command_from_gamepad
from sim.world import World
from tests.drivers.fakes import FakeGimbalLeash, FakeRplidar

OFFSET_COUNTS, NEWTONS_PER_COUNT = 8400.0, 0.01  # the fake board's load cell


class FakeRobot(Node):
    """The world on the wall clock (its heartbeat is the sim's: it stands in for the robot)."""

    def __init__(self, world: World, board: FakeGimbalLeash) -> None:
        super().__init__("sim")
        self.world = world
        self.board = board
        self.ranges = np.zeros(world.cfg.lidar.num_beams)  # the latest cast, read by the lidar
        self.subscribe("interface", self.on_interface)
        self.every(500.0, self.physics, name="physics")
        self.every(20.0, self.sense)

    def on_start(self) -> None:
        self.world.utime = self.now_utime()

    def on_interface(self, msg: gamepad_lcmt) -> None:
        self.world.set_command(command_from_gamepad(msg), self.now_utime())

    def physics(self) -> None:
        w = self.world
        w.step(max(0, self.now_utime() - w.utime) * 1e-6)
        self.publish(
            "state_estimator", w.odometry.message(w.roll, w.pitch, w.cfg.robot.body_height)
        )

    def sense(self) -> None:
        self.ranges = self.world.lidar_ranges()  # swapped whole: the lidar thread reads it
        self.board.force_n = self.world.measured_tension()[0]

    def lidar_ranges_mm(self, k: int, angles_deg: np.ndarray) -> np.ndarray:
        """Device angles (clockwise) -> the cast's beams (counter-clockwise from -pi) [mm]."""
        ranges = self.ranges
        n = len(ranges)
        beam = np.rint((-np.radians(angles_deg) + math.pi) / (2 * math.pi / n)).astype(int) % n
        return ranges[beam] * 1000.0


def main() -> None:
    ap = argparse.ArgumentParser(prog="tests.drivers.fake_robot")
    ap.add_argument("--scenario", required=True)
    ap.add_argument("--lcm-url", required=True)
    ap.add_argument("--lidar", required=True, help="where to link the fake RPLIDAR's pty")
    ap.add_argument("--board", required=True, help="where to link the fake board's pty")
    ap.add_argument("--duration", type=float, default=120.0)
    args = ap.parse_args()
    scenario = Scenario.load(args.scenario)
    board = FakeGimbalLeash(
        Path(args.board), offset=OFFSET_COUNTS, newtons_per_count=NEWTONS_PER_COUNT
    )
    robot = FakeRobot(World.from_scenario(scenario, seed=scenario.seed), board)
    lidar = FakeRplidar(Path(args.lidar), robot.lidar_ranges_mm)
    runtime = ProcessRuntime(robot, lcm_url=args.lcm_url)
    lidar.plug()
    board.plug()
    print("plugged", flush=True)
    try:
        runtime.run(args.duration)
    finally:
        lidar.unplug()
        board.unplug()


if __name__ == "__main__":
    main()

"""Helpers for the sim tests: small in-memory maps, a world builder and a scripted commander."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from domain.occupancy_map import OccupancyGrid
from runtime.node import Node
from sim.config import sim_config
from sim.robot import Command, gamepad_from_command
from sim.world import World, WorldStart

RES = 0.05  # [m/cell]


def box_grid(x0: float, x1: float, y0: float, y1: float, size=(10.0, 8.0)) -> OccupancyGrid:
    """Walls everywhere except the free rectangle [x0, x1] x [y0, y1]."""
    occ = np.ones((round(size[1] / RES), round(size[0] / RES)), dtype=bool)
    occ[round(y0 / RES) : round(y1 / RES), round(x0 / RES) : round(x1 / RES)] = False
    return OccupancyGrid(occ, RES)


def make_world(start: WorldStart, *, noise: bool = False, grid=None, seed: int = 0) -> World:
    """A world with the `compliant` person, whose mechanics these tests check against the
    paper's regression (tests/sim/test_profiles.py covers the other people)."""
    return World(
        sim_config({"profile": "compliant", "noise": noise}, "test: sim"),
        grid if grid is not None else box_grid(0.2, 19.8, 0.2, 9.8, size=(20.0, 10.0)),
        start,
        leash_length=1.2,
        robot_radius=0.2,
        person_radius=0.2,
        seed=seed,
    )


class Commander(Node):
    """Publishes `interface` at 100 Hz with the command `script(t)` (None = send nothing)."""

    def __init__(self, script: Callable[[float], Command | None]) -> None:
        super().__init__("control")
        self.script = script
        self.every(100.0, self.send)

    def send(self) -> None:
        cmd = self.script(self.now())
        if cmd is not None:
            self.publish("interface", gamepad_from_command(cmd))


def drive(world: World, seconds: float, cmd: Command, period: float = 0.01) -> None:
    """Hold `cmd` for `seconds`, re-sent every `period` like control's 100 Hz stream."""
    for _ in range(round(seconds / period)):
        world.step(period, cmd)

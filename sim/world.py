"""The simulated world in one object, stepped at the controller's 2 ms tick (architecture §5):
the robot's velocity tracking with leash drag and gait noise, the leash, the person, wall
contacts, the gimbal and the drifting odometry; sensors are read from it on demand.

This is the in-process API: tests and helpers drive `World.step(dt, command)` directly; the
LCM-facing `sim.node.SimNode` wraps it. Random numbers come from numpy Generators seeded from one
seed, one independent stream per concern, so that e.g. rendering more frames never changes the
robot's path. The planner's model (domain.model) is deliberately not used here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from domain.occupancy_map import OccupancyGrid
from domain.scenario import Scenario
from sim.camera import CameraPose, DepthCamera, Gimbal
from sim.collision import Body, Collision, WallDistance
from sim.config import SimConfig, sim_config
from sim.leash import Leash
from sim.lidar import Lidar
from sim.odometry import Odometry
from sim.person import Person
from sim.randomness import RandomStream
from sim.robot import Command, GaitNoise, VelocityTracker, loaded_velocity

ROBOT, PERSON = 0, 1


@dataclass(frozen=True)
class WorldStart:
    """Initial condition: robot pose and person position in the map frame [m, m, rad, m, m]."""

    robot_x: float
    robot_y: float
    robot_theta: float
    person_x: float
    person_y: float


class World:
    def __init__(
        self,
        cfg: SimConfig,
        grid: OccupancyGrid,
        start: WorldStart,
        *,
        leash_length: float,
        robot_radius: float,
        person_radius: float,
        seed: int,
        start_utime: int = 0,
    ) -> None:
        self.cfg = cfg
        self.grid = grid
        streams = [
            np.random.default_rng(s)
            for s in np.random.SeedSequence(seed + cfg.seed_offset).spawn(5)
        ]
        rand = RandomStream(streams[0])
        self._lidar_rng, self._camera_rng, self._cell_rng = streams[1:4]
        self.noise = cfg.noise
        self.tick_dt = cfg.robot.control_dt
        self.tick_utime = round(self.tick_dt * 1e6)
        self.utime = start_utime
        walls = WallDistance(grid)
        r = cfg.robot.radius if cfg.robot.radius is not None else robot_radius
        pr = cfg.person.radius if cfg.person.radius is not None else person_radius
        self.robot = Body(ROBOT, start.robot_x, start.robot_y, r, walls)
        self.person_body = Body(PERSON, start.person_x, start.person_y, pr, walls)
        self.theta = start.robot_theta
        self.leash = Leash(cfg.leash, cfg.leash.length or leash_length, cfg.person.arm_stiffness)
        heading = math.atan2(start.robot_y - start.person_y, start.robot_x - start.person_x)
        self.person = Person(
            cfg.person, heading, self.tick_dt, RandomStream(streams[4]), self.noise
        )
        self.tracker = VelocityTracker(cfg.robot)
        self.gait = GaitNoise(cfg.robot, rand, self.noise)
        self.odometry = Odometry(cfg.odometry, rand, self.noise)
        self.gimbal = Gimbal(cfg.gimbal)
        self.lidar = Lidar(cfg.lidar, grid)
        self.camera = DepthCamera(cfg.camera, grid)
        self.robot_velocity = (0.0, 0.0, 0.0)  # world vx, vy, omega [m/s, m/s, rad/s]
        self.roll = self.pitch = 0.0
        self.spring = 0.0  # tension carried by the extended leash [N]
        self.last_command_utime: int | None = None
        self.commands_received = 0
        self.command_timeouts = 0
        self._timed_out = True

    @classmethod
    def from_scenario(cls, scenario: Scenario, *, seed: int, cfg: SimConfig | None = None) -> World:
        """The scenario's map, robot start and person start; `cfg` defaults to its sim section
        (with its person profile)."""
        if cfg is None:
            cfg = sim_config(scenario.sections.get("sim", {}), f"{scenario.path}: sim")
        s = scenario.start
        px, py = scenario.person_start_xy()
        m = scenario.model
        return cls(
            cfg,
            OccupancyGrid.load(scenario.map_path),
            WorldStart(s.x, s.y, s.theta, px, py),
            leash_length=m.leash_length,
            robot_radius=m.robot_radius,
            person_radius=m.person_radius,
            seed=seed,
        )

    # --- inputs --------------------------------------------------------------------------
    def set_command(self, cmd: Command, utime: int | None = None) -> None:
        """A valid `interface` command arrived (at `utime`, default now)."""
        self.tracker.set_command(cmd)
        self.last_command_utime = self.utime if utime is None else utime
        self.commands_received += 1
        self._timed_out = False

    @property
    def command_lost(self) -> bool:
        """Commands were coming and stopped: the watchdog has set the target to zero."""
        return self._timed_out and self.commands_received > 0

    # --- dynamics ------------------------------------------------------------------------
    def step(self, dt: float, command: Command | None = None) -> None:
        """Advance by dt (whole 2 ms ticks), optionally applying a new command first."""
        if command is not None:
            self.set_command(command)
        for _ in range(max(0, round(dt / self.tick_dt))):
            self._tick()

    def _tick(self) -> None:
        cfg = self.cfg
        dt = self.tick_dt
        stale = (
            self.last_command_utime is None
            or self.utime - self.last_command_utime > cfg.robot.command_timeout * 1e6
        )
        if stale and not self._timed_out:
            self.tracker.set_command(Command())  # watchdog: walk to a stop, never keep going
            self.command_timeouts += 1
            self._timed_out = True
        tracked = self.tracker.tick()
        e_l = self.leash_unit
        vwx, vwy, w = loaded_velocity(cfg.robot, tracked, self.theta, self.spring, e_l)
        speed = math.hypot(tracked[0], tracked[1]) + 0.3 * abs(tracked[2])
        dvx, dvy, dw, self.roll, self.pitch = self.gait.sample(dt, speed)
        c, s = math.cos(self.theta), math.sin(self.theta)
        vwx += c * dvx - s * dvy
        vwy += s * dvx + c * dvy
        w += dw
        mx, my = self.robot.move(vwx * dt, vwy * dt, self.utime)
        vwx, vwy = (vwx if mx else 0.0), (vwy if my else 0.0)
        self.theta = math.remainder(self.theta + w * dt, 2 * math.pi)
        self.robot_velocity = (vwx, vwy, w)
        # Person, pulled toward the robot along the leash.
        pvx, pvy = self.person.step(self.spring, math.atan2(e_l[1], e_l[0]))
        px, py = self.person_body.move(pvx * dt, pvy * dt, self.utime)
        if not (px and py):
            self.person.stop_along(not px, not py)
        # Leash force from the new geometry.
        e_l = self.leash_unit
        pvx, pvy = self.person.velocity
        rate = (vwx - pvx) * e_l[0] + (vwy - pvy) * e_l[1]
        self.spring = self.leash.spring_force(self.leash_distance, rate)
        cb = math.cos(self.theta)
        sb = math.sin(self.theta)
        self.odometry.step(dt, (cb * vwx + sb * vwy, -sb * vwx + cb * vwy), w)
        self.gimbal.step(dt)
        self.utime += self.tick_utime

    # --- state -----------------------------------------------------------------------------
    @property
    def robot_pose(self) -> tuple[float, float, float]:
        return self.robot.x, self.robot.y, self.theta

    @property
    def person_xy(self) -> tuple[float, float]:
        return self.person_body.x, self.person_body.y

    @property
    def leash_distance(self) -> float:
        return math.hypot(self.robot.x - self.person_body.x, self.robot.y - self.person_body.y)

    @property
    def leash_unit(self) -> tuple[float, float]:
        """e_l, from the person to the robot."""
        dx, dy = self.robot.x - self.person_body.x, self.robot.y - self.person_body.y
        d = math.hypot(dx, dy)
        return (dx / d, dy / d) if d > 1e-9 else (1.0, 0.0)

    @property
    def tension(self) -> float:
        """True tension at the load cell [N]."""
        return self.leash.true_tension(self.spring)

    @property
    def taut(self) -> bool:
        return self.spring > 0.0

    @property
    def collisions(self) -> list[Collision]:
        return sorted(self.robot.collisions + self.person_body.collisions, key=lambda c: c.utime)

    # --- sensors ---------------------------------------------------------------------------
    def measured_tension(self) -> tuple[float, bool]:
        """Load-cell reading [N] and validity."""
        c = self.cfg.leash
        if not self.noise:
            return self.tension, True
        valid = self._cell_rng.random() >= c.cell_dropout
        return self.tension + c.cell_noise * float(self._cell_rng.standard_normal()), valid

    def lidar_ranges(self) -> np.ndarray:
        px, py = self.person_xy
        person = (px, py, self.cfg.person.body_radius)
        return self.lidar.scan(self.robot_pose, person, self._lidar_rng if self.noise else None)

    def camera_pose(self) -> CameraPose:
        return self.camera.pose(self.robot_pose, self.gimbal.pan, self.gimbal.tilt)

    def depth_image(self) -> tuple[np.ndarray, CameraPose]:
        """16-bit millimetre depth and the camera pose it was taken from."""
        pose = self.camera_pose()
        px, py = self.person_xy
        p = self.cfg.person
        depth = self.camera.render(pose, (px, py, p.body_radius, p.height))
        return self.camera.sense(depth, self._camera_rng if self.noise else None), pose

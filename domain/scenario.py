"""Scenarios (architecture §7): a YAML file naming a map, the robot's start pose, the person's
start (relative to the robot, or absolute), the goal, and optional overrides of the model and
of each process's parameters.

    name: paper_doorway
    map: map.yaml              # ROS map_server YAML, relative to this file
    start: {x: 1.5, y: 2.0, theta: 0.0}   # robot pose [m, m, rad]
    person: {phi: 0.0, l: 1.2} # bearing in robot frame (0 = behind) [rad], distance [m]
                               # or absolute: {x: 0.3, y: 2.0}
    goal: {x: 17.0, y: 6.0, theta: 1.57, tolerance: 0.5}  # the person's destination [m, m, rad, m]
                               # theta is optional: omitted, any final heading will do
    timeout_s: 120.0
    seed: 0
    model: {...}   # domain.model.ModelParams overrides
    sim: {...}     # sim.config.SimConfig overrides (likewise perception, planning, control)

Each process validates its own section with `Scenario.section`, so an error names the file and
the key wherever it is read.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TypeVar

import numpy as np

from domain.config import ConfigError, from_dict, load_yaml
from domain.model import ModelParams, Q, person_position
from domain.occupancy_map import OccupancyGrid
from domain.se2 import wrap_angle

T = TypeVar("T")

PROCESS_SECTIONS = ("sim", "perception", "planning", "control")
LEASH_SAMPLES = 25  # points checked along the start's leash [-]


@dataclass(frozen=True)
class Pose2:
    x: float  # [m]
    y: float  # [m]
    theta: float = 0.0  # [rad]


@dataclass(frozen=True)
class PersonStart:
    phi: float = 0.0  # bearing of the person in the robot frame, 0 = straight behind [rad]
    l: float | None = None  # robot-person distance, default the leash length [m]
    x: float | None = None  # absolute position instead of (phi, l) [m]
    y: float | None = None


@dataclass(frozen=True)
class Goal:
    x: float  # the person's destination [m]
    y: float  # [m]
    theta: float | None = None  # final heading of the pair [rad]; None = any heading
    tolerance: float = 0.5  # reached when the person is within this distance [m]


@dataclass(frozen=True)
class ScenarioFile:
    """The file's own schema (sections for processes stay raw until each process reads them)."""

    map: str
    start: Pose2
    goal: Goal
    name: str = ""
    person: PersonStart = field(default_factory=PersonStart)
    timeout_s: float = 120.0  # [s]
    seed: int = 0
    model: dict = field(default_factory=dict)
    sim: dict = field(default_factory=dict)
    perception: dict = field(default_factory=dict)
    planning: dict = field(default_factory=dict)
    control: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Scenario:
    path: Path
    name: str
    map_path: Path
    start: Pose2
    person: PersonStart
    goal: Goal
    timeout_s: float
    seed: int
    model: ModelParams
    sections: dict

    @classmethod
    def load(cls, path: str | Path) -> Scenario:
        path = Path(path)
        if path.is_dir():
            path = path / "scenario.yaml"
        raw = from_dict(ScenarioFile, load_yaml(path), str(path))
        map_path = (path.parent / raw.map).resolve()
        if not map_path.exists():
            raise ConfigError(f"{path}: map: no such file {map_path}")
        model = from_dict(ModelParams, raw.model, f"{path}: model")
        person = raw.person
        if (person.x is None) != (person.y is None):
            raise ConfigError(f"{path}: person: give both x and y, or neither")
        sections = {name: getattr(raw, name) for name in PROCESS_SECTIONS}
        return cls(
            path,
            raw.name or path.parent.name,
            map_path,
            raw.start,
            person,
            raw.goal,
            raw.timeout_s,
            raw.seed,
            model,
            sections,
        )

    def section(self, name: str, cls: type[T]) -> T:
        """The typed configuration of process `name`, defaults overlaid with the file's."""
        return from_dict(cls, self.sections.get(name, {}), f"{self.path}: {name}")

    def initial_q(self) -> np.ndarray:
        """q0 = (x, y, theta, phi, l) at the start, from the robot pose and the person start."""
        s, p = self.start, self.person
        if p.x is not None and p.y is not None:
            dx, dy = s.x - p.x, s.y - p.y  # person -> robot = e_l * l
            l = math.hypot(dx, dy)
            phi = s.theta - math.atan2(dy, dx)
        else:
            l = self.model.leash_length if p.l is None else p.l
            phi = p.phi
        if l > self.model.leash_length + 1e-6:
            raise ConfigError(f"{self.path}: person: {l:.2f} m from the robot exceeds the leash")
        phi = wrap_angle(phi)
        return np.array([s.x, s.y, s.theta, phi, l])

    def person_start_xy(self) -> tuple[float, float]:
        return person_position(Q(*self.initial_q()))

    def start_problems(self, grid: OccupancyGrid) -> list[str]:
        """What keeps the pair from standing at its start: the robot's or the person's
        footprint off the map or overlapping a wall (or unknown space), or the leash between
        them through a wall. Empty when the start is sound."""
        px, py = (float(v) for v in self.person_start_xy())
        x_min, x_max, y_min, y_max = grid.extent
        out = []
        for who, x, y, radius in (
            ("robot", self.start.x, self.start.y, self.model.robot_radius),
            ("person", px, py, self.model.person_radius),
        ):
            if not (x_min <= x < x_max and y_min <= y < y_max):
                out.append(f"the {who} starts off the map at ({x:.2f}, {y:.2f})")
            elif (clearance := float(grid.distance_at(x, y, blocked=True))) <= radius:
                out.append(
                    f"the {who} starts inside a wall at ({x:.2f}, {y:.2f}): {clearance:.2f} m "
                    f"from the nearest obstacle, its radius is {radius:.2f} m"
                )
        s = np.linspace(0.0, 1.0, LEASH_SAMPLES)
        lx, ly = px + s * (self.start.x - px), py + s * (self.start.y - py)
        if grid.is_occupied(lx, ly).any():
            out.append("the leash from the person to the robot crosses a wall at the start")
        return out

    def check_start(self, grid: OccupancyGrid) -> None:
        """Raise ConfigError (one line, every problem) when the start is not sound."""
        if problems := self.start_problems(grid):
            raise ConfigError(f"{self.path}: start: {'; '.join(problems)}")

"""The stack table: every process of the guide-dog stack, once (docs/architecture.md §2).

The launcher's process table (`apps.processes`), the lockstep runner and the replay tests
(`build_nodes`), the service table's heartbeat channels (`runtime.services`), the scenario's
process sections (`domain.scenario`) and the drivers' configuration all read it. Node and
configuration classes are named, not imported, so reading the table costs nothing and the
domain does not depend on the processes it lists.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from domain.config import ConfigError

if TYPE_CHECKING:
    from domain.scenario import Scenario
    from runtime.node import Node

SIM = "sim"  # the robot, its sensors and the person; replaced by the drivers on a real robot
NODE = "node"  # an online process the scenario configures: perception, planning, control
LAUNCHER = "launcher"  # the mission monitor inside the launcher
DRIVER = "driver"  # a real robot's sensor driver (`drivers/`), configured by a hardware file


@dataclass(frozen=True)
class StackProcess:
    name: str
    kind: str  # SIM, NODE, LAUNCHER or DRIVER
    entry: str  # the module run with `python -m`
    node_class: str = ""  # "module:Class" of its node (SIM, NODE), built by `build_node`
    config_class: str = ""  # "module:Class" of its scenario section (SIM, NODE)
    #: A crashed or hung process is restarted by the launcher; if not, the mission fails. The
    #: sim is the robot and the world: a restart would be a different world.
    restartable: bool = True
    #: SCHED_FIFO priority where the OS allows it (0 = normal scheduling). Control's 100 Hz
    #: tick meets its 2 ms p99 jitter target on a loaded 2-core machine only with it; planning,
    #: below control, so that the sim's and perception's work does not stretch its solves.
    realtime_priority: int = 0
    #: Runs on a CPU of its own where the machine has two or more, the other processes on the
    #: rest (`apps.supervisor.reserve_cpu`): the planner's solves then keep their caches warm
    #: between plans and are not preempted by the sim's and perception's bursts.
    own_cpu: bool = False


#: In this order: the lockstep runtime steps the nodes so (sim first, so its sensors of an
#: instant reach perception in that instant) and the service table lists their heartbeats so.
STACK: tuple[StackProcess, ...] = (
    StackProcess("sim", SIM, "apps.sim", "sim.node:SimNode", "sim.config:SimConfig",
                 restartable=False),
    StackProcess("perception", NODE, "apps.perception", "perception.node:PerceptionNode",
                 "perception.config:PerceptionConfig"),
    StackProcess("planning", NODE, "apps.planning", "planning.node:PlanningNode",
                 "planning.config:PlanningConfig", realtime_priority=10, own_cpu=True),
    StackProcess("control", NODE, "apps.control", "control.node:ControlNode",
                 "control.config:ControlConfig", realtime_priority=20),
    StackProcess("launcher", LAUNCHER, "apps.launch"),
    StackProcess("rplidar", DRIVER, "apps.rplidar"),
    StackProcess("camera", DRIVER, "apps.camera"),
    StackProcess("gimbal_leash", DRIVER, "apps.gimbal_leash"),
)  # fmt: skip


def processes(*kinds: str) -> tuple[StackProcess, ...]:
    """The table's processes of the given kinds (all if none), in table order."""
    return tuple(p for p in STACK if not kinds or p.kind in kinds)


def names(*kinds: str) -> tuple[str, ...]:
    return tuple(p.name for p in processes(*kinds))


#: The nodes of a simulated mission, in stepping order; also the scenario's process sections.
SIMULATED_NODES = names(SIM, NODE)


def process(name: str) -> StackProcess:
    for p in STACK:
        if p.name == name:
            return p
    raise KeyError(f"{name!r} is not a process of the stack ({', '.join(names())})")


def _load(ref: str) -> Any:
    module, _, attr = ref.partition(":")
    return getattr(importlib.import_module(module), attr)


def validate_sections(scenario: Scenario) -> None:
    """Check every process's section of the scenario, and the start against the map, up
    front, so a typo or a start inside a wall stops the launch with one line naming the file
    instead of a dead child process (ConfigError)."""
    from domain.occupancy_map import OccupancyGrid

    for p in processes(SIM, NODE):
        scenario.section(p.name, _load(p.config_class))
    scenario.check_start(OccupancyGrid.load(scenario.map_path))


def build_node(name: str, scenario: Scenario, seed: int) -> Node:
    """The node of the simulated process `name` for `scenario` and `seed`."""
    p = process(name)
    if not p.node_class:
        raise KeyError(f"{name} has no node to build in a simulated mission")
    try:
        return _load(p.node_class).from_scenario(scenario, seed=seed)
    except (FileNotFoundError, ValueError) as exc:
        raise ConfigError(f"{scenario.path}: {exc}") from None


def build_nodes(scenario: Scenario, seed: int, *, with_sim: bool = True) -> list[Node]:
    """The simulated mission's nodes (the sim optional), in stepping order."""
    kinds = (SIM, NODE) if with_sim else (NODE,)
    return [build_node(name, scenario, seed) for name in names(*kinds)]

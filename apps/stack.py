"""Building the stack's nodes from a scenario, once, for every way of running them."""

from __future__ import annotations

from domain.occupancy_map import OccupancyGrid
from domain.scenario import Scenario
from runtime.cli import UserError
from runtime.node import Node


def validate_sections(scenario: Scenario) -> None:
    """Check every process's section of the scenario, and the start against the map, up
    front, so a typo or a start inside a wall stops the launch with one line naming the file
    instead of a dead child process."""
    from control.config import ControlConfig
    from perception.config import PerceptionConfig
    from planning.config import PlanningConfig
    from sim.config import SimConfig

    for name, cls in (("sim", SimConfig), ("perception", PerceptionConfig),
                      ("planning", PlanningConfig), ("control", ControlConfig)):  # fmt: skip
        scenario.section(name, cls)
    scenario.check_start(OccupancyGrid.load(scenario.map_path))


def build_nodes(scenario: Scenario, seed: int, *, with_sim: bool = True) -> list[Node]:
    """sim (optional), perception, planning, control: the order lockstep steps them in."""
    from control.node import ControlNode
    from perception.node import PerceptionNode
    from planning.node import PlanningNode
    from sim.node import SimNode

    try:
        nodes: list[Node] = [SimNode.from_scenario(scenario, seed=seed)] if with_sim else []
        nodes += [
            PerceptionNode.from_scenario(scenario, seed=seed),
            PlanningNode.from_scenario(scenario, seed=seed),
            ControlNode.from_scenario(scenario, seed=seed),
        ]
    except (FileNotFoundError, ValueError) as exc:
        raise UserError(f"{scenario.path}: {exc}") from None
    return nodes

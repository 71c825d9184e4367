"""Building the stack's nodes from a scenario, once, for every way of running them."""

from __future__ import annotations

import dataclasses

from core.cli import UserError
from core.node import Node
from core.scenario import Scenario


def validate_sections(scenario: Scenario) -> None:
    """Check every process's section of the scenario up front, so a typo stops the launch
    with one line naming the file and key instead of a dead child process."""
    from control.config import ControlConfig
    from perception.config import PerceptionConfig
    from planning.config import PlanningConfig
    from sim.config import SimConfig

    for name, cls in (("sim", SimConfig), ("perception", PerceptionConfig),
                      ("planning", PlanningConfig), ("control", ControlConfig)):  # fmt: skip
        scenario.section(name, cls)


#: In lockstep a solve takes no simulated time, so a wall-clock deadline would only make a run
#: depend on how busy the machine is; the solvers' iteration caps still bound the work.
LOCKSTEP_PLANNING = {"local": {"deadline_s": 1e3, "cold_deadline_s": 1e3}}


def for_lockstep(scenario: Scenario) -> Scenario:
    """The scenario with the MPC's wall-clock deadlines lifted (see LOCKSTEP_PLANNING)."""
    planning = dict(scenario.sections.get("planning", {}))
    for key, values in LOCKSTEP_PLANNING.items():
        planning[key] = {**planning.get(key, {}), **values}
    return dataclasses.replace(scenario, sections={**scenario.sections, "planning": planning})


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

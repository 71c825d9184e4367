from core.process_main import serve
from planning.node import PlanningNode

serve("planning", "global path and hybrid taut/slack local MPC", PlanningNode.from_scenario)

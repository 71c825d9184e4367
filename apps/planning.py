from planning.node import PlanningNode
from runtime.process_main import serve

serve("planning", "global path and hybrid taut/slack local MPC", PlanningNode.from_scenario)

from runtime.process_main import serve
from sim.node import SimNode

serve("sim", "simulated Mini Cheetah, leash, person and sensors", SimNode.from_scenario)

"""The control process: the 100 Hz command loop to the robot (control.node.ControlNode)."""

from control.node import ControlNode
from runtime.process_main import serve

if __name__ == "__main__":
    serve("control", "100 Hz robot command loop with its safety layer", ControlNode.from_scenario)

"""The perception process: `python -m apps.perception --scenario S` (perception.node)."""

from perception.node import PerceptionNode
from runtime.process_main import serve

if __name__ == "__main__":
    serve("perception", "localization, person tracking, hybrid state", PerceptionNode.from_scenario)

"""The perception process: `python -m apps.perception --scenario S` (perception.node)."""

from core.process_main import serve
from perception.node import PerceptionNode

if __name__ == "__main__":
    serve("perception", "localization, person tracking, hybrid state", PerceptionNode.from_scenario)

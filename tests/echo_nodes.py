"""Two tiny nodes for runtime tests: a pinger that publishes goals with a seeded random payload
and an echoer that answers each goal on `global_path`. Run one as a process with
`python -m tests.echo_nodes ping|echo LCM_URL DURATION_S [follow]` (follow: the log's clock)."""

from __future__ import annotations

import sys

import numpy as np

from lcmtypes.global_path_lcmt import global_path_lcmt
from lcmtypes.guide_goal_lcmt import guide_goal_lcmt
from runtime.node import Node
from runtime.process import ProcessRuntime


class Pinger(Node):
    main_task = "ping"

    def __init__(self, seed: int = 0, rate_hz: float = 20.0) -> None:
        super().__init__("launcher")
        self.rng = np.random.default_rng(seed)
        self.count = 0
        self.every(rate_hz, self.ping)

    def ping(self) -> None:
        msg = guide_goal_lcmt()
        msg.utime = self.now_utime()
        msg.goal_id = self.count
        msg.x, msg.y = (float(v) for v in self.rng.normal(size=2))
        msg.valid = True
        self.count += 1
        self.publish("guide_goal", msg)


class Echoer(Node):
    def __init__(self) -> None:
        super().__init__("planning")
        self.received = 0
        self.subscribe("guide_goal", self.on_goal)

    def on_goal(self, goal: guide_goal_lcmt) -> None:
        self.received += 1
        out = global_path_lcmt()
        out.utime = self.now_utime()
        out.goal_id = goal.goal_id
        out.num_points = 1
        out.x, out.y = [goal.x], [goal.y]
        out.theta = out.phi = out.l = out.t = [0.0]
        out.valid = True
        self.publish("global_path", out)


if __name__ == "__main__":
    role, url, duration = sys.argv[1], sys.argv[2], float(sys.argv[3])
    node = Pinger() if role == "ping" else Echoer()
    follow = sys.argv[4:] == ["follow"]
    ProcessRuntime(node, lcm_url=url, follow_log_clock=follow).run(duration)

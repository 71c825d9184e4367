"""Stand-ins for the control process's peers in lockstep tests: the robot's state estimator
(500 Hz), perception's hybrid state (50 Hz) and a planner (10 Hz), each switchable, plus a
builder of `local_plan_lcmt` messages and a recorder of what control publishes."""

from __future__ import annotations

import json
from collections.abc import Sequence

from control.config import ControlConfig
from control.node import ControlNode
from domain.model import ModelParams
from lcmtypes.gamepad_lcmt import gamepad_lcmt
from lcmtypes.hybrid_state_lcmt import hybrid_state_lcmt
from lcmtypes.local_plan_lcmt import local_plan_lcmt
from lcmtypes.process_status_lcmt import process_status_lcmt
from lcmtypes.state_estimator_lcmt import state_estimator_lcmt
from lcmtypes.velocity_command_lcmt import velocity_command_lcmt
from runtime.lockstep import LockstepRuntime
from runtime.node import Node


def make_plan(
    utime: int,
    t: Sequence[float],
    vx: Sequence[float],
    vy: Sequence[float] | None = None,
    omega: Sequence[float] | None = None,
    *,
    plan_id: int = 1,
    status: int = 0,
    mode: Sequence[int] | None = None,
) -> local_plan_lcmt:
    n = len(t)
    msg = local_plan_lcmt()
    msg.utime = utime
    msg.plan_id = plan_id
    msg.status = status
    msg.solver = "test"
    msg.num_knots = n
    msg.t = [float(v) for v in t]
    msg.x = msg.y = msg.theta = msg.phi = [0.0] * n
    msg.l = [1.2] * n
    msg.mode = list(mode) if mode is not None else [1] * n
    msg.force = [20.0] * n
    msg.vx = [float(v) for v in vx]
    msg.vy = [float(v) for v in vy] if vy is not None else [0.0] * n
    msg.omega = [float(v) for v in omega] if omega is not None else [0.0] * n
    msg.valid = True
    return msg


class Peers(Node):
    """The robot, perception and a planner, as far as control can tell."""

    def __init__(self) -> None:
        super().__init__("sim")
        self.robot_alive = True
        self.state_on = True
        self.state_valid = True
        self.tension = 20.0  # [N]
        self.robot_vx = 0.0  # the forward speed the robot reports [m/s]
        self.plan_u: tuple[float, float, float] | None = None  # a constant plan, 3 s horizon
        self.plan_id = 0
        self.every(500.0, self.publish_robot)
        self.every(50.0, self.publish_state)
        self.every(10.0, self.publish_plan)

    def publish_robot(self) -> None:
        if self.robot_alive:
            msg = state_estimator_lcmt()
            msg.vBody = [self.robot_vx, 0.0, 0.0]
            self.publish("state_estimator", msg)

    def publish_state(self) -> None:
        if self.state_on:
            msg = hybrid_state_lcmt()
            msg.utime = self.now_utime()
            msg.l = 1.2
            msg.mode = 1
            msg.tension = self.tension
            msg.valid = self.state_valid
            self.publish("hybrid_state", msg)

    def publish_plan(self) -> None:
        if self.plan_u is not None:
            self.plan_id += 1
            n = 31
            t = [0.1 * k for k in range(n)]
            vx, vy, w = ([v] * n for v in self.plan_u)
            self.publish(
                "local_plan", make_plan(self.now_utime(), t, vx, vy, w, plan_id=self.plan_id)
            )


class Rig:
    """Control and its peers in lockstep, with everything control publishes decoded."""

    def __init__(self, cfg: ControlConfig | None = None, params: ModelParams | None = None):
        self.peers = Peers()
        self.control = ControlNode(cfg or ControlConfig(), params or ModelParams())
        self.rt = LockstepRuntime([self.peers, self.control])
        self.commands: list[velocity_command_lcmt] = []
        self.gamepads: list[gamepad_lcmt] = []
        self.statuses: list[process_status_lcmt] = []
        self.rt.listen("velocity_command", self._on_command)
        self.rt.listen("interface", lambda c, d: self.gamepads.append(gamepad_lcmt.decode(d)))
        self.rt.listen("status_control", self._on_status)

    def _on_command(self, channel: str, data: bytes) -> None:
        self.commands.append(velocity_command_lcmt.decode(data))

    def _on_status(self, channel: str, data: bytes) -> None:
        self.statuses.append(process_status_lcmt.decode(data))

    def run(self, seconds: float) -> list[velocity_command_lcmt]:
        """Run and return the commands published meanwhile."""
        start = len(self.commands)
        self.rt.run_for(seconds)
        return self.commands[start:]

    def inject(self, channel: str, msg: object) -> None:
        self.rt.inject(channel, msg.encode())  # type: ignore[attr-defined]

    @property
    def last(self) -> velocity_command_lcmt:
        return self.commands[-1]

    def published_detail(self) -> dict:
        """The `detail` of the newest heartbeat control published (1 Hz)."""
        return json.loads(self.statuses[-1].detail)

"""The service table: every LCM channel of the stack, its message type, expected rate and
whether the launcher logs it (openpilot's `services.py`, STYLE.md).

Publishers, receivers (for health), the launcher, lcm-spy instructions and the tests all read
this one table; a channel that is not here cannot be published or subscribed.
"""

from __future__ import annotations

from dataclasses import dataclass

from lcmtypes.depth_image_lcmt import depth_image_lcmt
from lcmtypes.estop_lcmt import estop_lcmt
from lcmtypes.gamepad_lcmt import gamepad_lcmt
from lcmtypes.gimbal_command_lcmt import gimbal_command_lcmt
from lcmtypes.gimbal_state_lcmt import gimbal_state_lcmt
from lcmtypes.global_path_lcmt import global_path_lcmt
from lcmtypes.guide_goal_lcmt import guide_goal_lcmt
from lcmtypes.human_state_lcmt import human_state_lcmt
from lcmtypes.hybrid_state_lcmt import hybrid_state_lcmt
from lcmtypes.leash_tension_lcmt import leash_tension_lcmt
from lcmtypes.lidar_scan_lcmt import lidar_scan_lcmt
from lcmtypes.local_plan_lcmt import local_plan_lcmt
from lcmtypes.occupancy_grid_lcmt import occupancy_grid_lcmt
from lcmtypes.process_status_lcmt import process_status_lcmt
from lcmtypes.robot_pose_lcmt import robot_pose_lcmt
from lcmtypes.sim_ground_truth_lcmt import sim_ground_truth_lcmt
from lcmtypes.state_estimator_lcmt import state_estimator_lcmt
from lcmtypes.velocity_command_lcmt import velocity_command_lcmt


@dataclass(frozen=True)
class Service:
    """One channel: its type, the rate its publisher keeps [Hz] (0 = on event), logged or not."""

    channel: str
    msg_type: type
    rate_hz: float
    logged: bool = True
    publisher: str = ""


#: Processes of the stack that publish a heartbeat on `status_<name>`; the last three are the
#: real robot's sensor drivers (`drivers/`), started instead of the sim.
PROCESS_NAMES = (
    "sim", "perception", "planning", "control", "launcher", "rplidar", "camera", "gimbal_leash"
)  # fmt: skip

_SERVICES = [
    # The robot (or the sim standing in for it).
    Service("interface", gamepad_lcmt, 100.0, publisher="control"),
    Service("state_estimator", state_estimator_lcmt, 500.0, publisher="sim"),
    # Sensors.
    Service("lidar_scan", lidar_scan_lcmt, 10.0, publisher="sim"),
    Service("depth_image", depth_image_lcmt, 15.0, publisher="sim"),
    Service("leash_tension", leash_tension_lcmt, 100.0, publisher="sim"),
    Service("gimbal_state", gimbal_state_lcmt, 50.0, publisher="sim"),
    Service("gimbal_command", gimbal_command_lcmt, 15.0, publisher="perception"),
    Service("sim_ground_truth", sim_ground_truth_lcmt, 50.0, publisher="sim"),
    # Perception.
    Service("robot_pose", robot_pose_lcmt, 10.0, publisher="perception"),
    Service("robot_pose_odom", robot_pose_lcmt, 100.0, publisher="perception"),
    Service("human_state", human_state_lcmt, 15.0, publisher="perception"),
    Service("hybrid_state", hybrid_state_lcmt, 50.0, publisher="perception"),
    Service("map", occupancy_grid_lcmt, 0.5, publisher="perception"),
    # Planning.
    Service("guide_goal", guide_goal_lcmt, 0.0, publisher="launcher"),  # once, and on change
    Service("global_path", global_path_lcmt, 1.0, publisher="planning"),
    Service("local_plan", local_plan_lcmt, 10.0, publisher="planning"),
    # Control.
    Service("velocity_command", velocity_command_lcmt, 100.0, publisher="control"),
    Service("estop", estop_lcmt, 0.0, publisher="operator"),
    # Health.
    *(
        Service(f"status_{name}", process_status_lcmt, 1.0, publisher=name)
        for name in PROCESS_NAMES
    ),
]

SERVICES: dict[str, Service] = {s.channel: s for s in _SERVICES}


def service(channel: str) -> Service:
    """The table entry of `channel`; a channel missing from the table is a programming error."""
    try:
        return SERVICES[channel]
    except KeyError:
        raise KeyError(f"channel {channel!r} is not in runtime.services.SERVICES") from None


def status_channel(process_name: str) -> str:
    return f"status_{process_name}"


def markdown_table() -> str:
    """The channel table as it appears in the README (`python -m runtime.services`)."""
    rows = ["| channel | type | rate [Hz] | publisher | logged |", "|---|---|---|---|---|"]
    for s in _SERVICES:
        rate = f"{s.rate_hz:g}" if s.rate_hz > 0 else "on event"
        logged = "yes" if s.logged else "no"
        rows.append(
            f"| `{s.channel}` | `{s.msg_type.__name__}` | {rate} | {s.publisher} | {logged} |"
        )
    return "\n".join(rows)


if __name__ == "__main__":
    print(markdown_table())

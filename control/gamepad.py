"""Control's side of the robot's command mapping (`domain.gamepad`): the robot's controller
zeroes any axis whose magnitude is below its 0.075 deadband, so a small but real planned motion
(creeping through a doorway, a slow turn toward the person) would be silently dropped and the
robot would stall. Each axis is therefore rounded to whichever of 0 and ±deadband is nearer
before it is sent: the robot still gets a live zero for a stop, and a command that asks for
motion gets motion.
"""

from __future__ import annotations

import math

from domain.gamepad import velocity_from_gamepad, velocity_to_gamepad
from domain.model import U
from lcmtypes.gamepad_lcmt import gamepad_lcmt

ROBOT_DEADBAND = 0.075  # Cheetah-Software DesiredStateCommand deadband, per stick axis

#: What the robot reads from a message (re-exported for control's tests and benchmarks).
from_gamepad = velocity_from_gamepad


def past_deadband(v: float, band: float = ROBOT_DEADBAND) -> float:
    """`v` if the robot will act on it; otherwise the nearer of 0 and ±band."""
    if abs(v) >= band:
        return float(v)
    return math.copysign(band, v) if abs(v) >= 0.5 * band else 0.0


def to_gamepad(u: U) -> gamepad_lcmt:
    """The robot's command message for the body-frame velocity `u`, past the deadband."""
    return velocity_to_gamepad(U(*(past_deadband(float(v)) for v in u)))

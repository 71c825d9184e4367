"""The Mini Cheetah's command mapping, both directions (architecture §2).

With `use_rc = 0` the robot's locomotion MPC reads `gamepad_lcmt` on channel `interface` as
forward speed = leftStickAnalog[1] [m/s], lateral speed = -leftStickAnalog[0] [m/s] and yaw rate
= -rightStickAnalog[0] [rad/s] (mit-biomimetics/Cheetah-Software). Every other field (buttons,
triggers, the second right-stick axis) is sent as 0, so no button press can change the robot's
gait or control mode.

The robot's controller zeroes any axis whose magnitude is below its 0.075 deadband, so a small
but real planned motion (creeping through a doorway, a slow turn toward the person) would be
silently dropped and the robot would stall. Each axis is therefore rounded to whichever of 0 and
±deadband is nearer before it is sent: the robot still gets a live zero for a stop, and a command
that asks for motion gets motion.
"""

from __future__ import annotations

import math

from domain.model import U
from lcmtypes.gamepad_lcmt import gamepad_lcmt

ROBOT_DEADBAND = 0.075  # Cheetah-Software DesiredStateCommand deadband, per stick axis


def past_deadband(v: float, band: float = ROBOT_DEADBAND) -> float:
    """`v` if the robot will act on it; otherwise the nearer of 0 and ±band."""
    if abs(v) >= band:
        return float(v)
    return math.copysign(band, v) if abs(v) >= 0.5 * band else 0.0


def to_gamepad(u: U) -> gamepad_lcmt:
    """The robot's command message for the body-frame velocity `u`."""
    msg = gamepad_lcmt()
    vx, vy, omega = (past_deadband(float(v)) for v in u)
    msg.leftStickAnalog = [-vy, vx]
    msg.rightStickAnalog = [-omega, 0.0]
    return msg


def from_gamepad(msg: gamepad_lcmt) -> U:
    """The body-frame velocity the robot reads from `msg` (what the sim's robot tracks)."""
    left, right = msg.leftStickAnalog, msg.rightStickAnalog
    return U(float(left[1]), -float(left[0]), -float(right[0]))

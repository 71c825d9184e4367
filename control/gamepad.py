"""The Mini Cheetah's command mapping, both directions (DESIGN section 2).

With `use_rc = 0` the robot's locomotion MPC reads `gamepad_lcmt` on channel `interface` as
forward speed = leftStickAnalog[1] [m/s], lateral speed = -leftStickAnalog[0] [m/s] and yaw rate
= -rightStickAnalog[0] [rad/s] (mit-biomimetics/Cheetah-Software). Every other field (buttons,
triggers, the second right-stick axis) is sent as 0, so no button press can change the robot's
gait or control mode.
"""

from __future__ import annotations

from core.model import U
from lcmtypes.gamepad_lcmt import gamepad_lcmt


def to_gamepad(u: U) -> gamepad_lcmt:
    """The robot's command message for the body-frame velocity `u`."""
    msg = gamepad_lcmt()
    msg.leftStickAnalog = [-float(u.vy), float(u.vx)]
    msg.rightStickAnalog = [-float(u.omega), 0.0]
    return msg


def from_gamepad(msg: gamepad_lcmt) -> U:
    """The body-frame velocity the robot reads from `msg` (what the sim's robot tracks)."""
    left, right = msg.leftStickAnalog, msg.rightStickAnalog
    return U(float(left[1]), -float(left[0]), -float(right[0]))

"""The Mini Cheetah's command mapping, both directions, exactly (docs/architecture.md §2).

With `use_rc = 0` the robot's locomotion controller reads `gamepad_lcmt` on channel `interface`
as forward speed = leftStickAnalog[1] [m/s], lateral speed = -leftStickAnalog[0] [m/s] and yaw
rate = -rightStickAnalog[0] [rad/s] (mit-biomimetics/Cheetah-Software). Every other field
(buttons, triggers, the second right-stick axis) is 0, so no message can change the robot's gait
or control mode. Control (which also rounds past the robot's deadband, `control.gamepad`), the
sim's robot, identification and the benchmarks all map through these two functions.
"""

from __future__ import annotations

from domain.model import U
from lcmtypes.gamepad_lcmt import gamepad_lcmt


def velocity_to_gamepad(u: U) -> gamepad_lcmt:
    """The message that asks the robot for the body-frame velocity `u`, unchanged."""
    msg = gamepad_lcmt()
    msg.leftStickAnalog = [-float(u.vy), float(u.vx)]
    msg.rightStickAnalog = [-float(u.omega), 0.0]
    return msg


def velocity_from_gamepad(msg: gamepad_lcmt) -> U:
    """The body-frame velocity the robot reads from `msg`."""
    left, right = msg.leftStickAnalog, msg.rightStickAnalog
    return U(float(left[1]), -float(left[0]), -float(right[0]))

"""The Mini Cheetah's `gamepad_lcmt` mapping as published by the running node (control.gamepad)."""

from __future__ import annotations

import math

from control.config import ControlConfig
from control.gamepad import from_gamepad, to_gamepad
from domain.model import U
from tests.control.peers import Rig


def test_published_gamepad_has_the_robots_signs():
    rig = Rig(ControlConfig(max_accel=100.0, max_yaw_accel=100.0))
    rig.peers.plan_u = (0.5, 0.2, 0.3)  # forward, to the left, counter-clockwise
    rig.run(1.0)
    pad = rig.gamepads[-1]
    assert math.isclose(pad.leftStickAnalog[1], 0.5, rel_tol=1e-6)  # forward
    assert math.isclose(pad.leftStickAnalog[0], -0.2, rel_tol=1e-6)  # lateral = -left[0]
    assert math.isclose(pad.rightStickAnalog[0], -0.3, rel_tol=1e-6)  # yaw rate = -right[0]
    assert pad.rightStickAnalog[1] == 0.0
    assert pad.leftTriggerAnalog == pad.rightTriggerAnalog == 0.0
    buttons = ("leftBumper", "rightBumper", "leftTriggerButton", "rightTriggerButton", "back")
    buttons += ("start", "a", "b", "x", "y", "leftStickButton", "rightStickButton")
    assert all(getattr(pad, b) == 0 for b in buttons)
    robot_reads = from_gamepad(pad)
    assert all(
        math.isclose(a, b, rel_tol=1e-6) for a, b in zip(robot_reads, (0.5, 0.2, 0.3), strict=True)
    )


def test_mapping_round_trips_through_the_wire():
    u = U(-0.3, -0.1, 1.1)
    back = from_gamepad(type(to_gamepad(u)).decode(to_gamepad(u).encode()))
    assert all(math.isclose(a, b, rel_tol=1e-6) for a, b in zip(back, u, strict=True))


def test_small_commands_are_lifted_past_the_robots_deadband_or_zeroed():
    """The robot ignores |axis| < 0.075; a command asking for motion must still move it."""
    pad = to_gamepad(U(0.05, -0.03, 0.04))
    vx, vy, omega = from_gamepad(pad)
    assert math.isclose(vx, 0.075, rel_tol=1e-6)  # 0.05 is nearer 0.075 than 0
    assert vy == 0.0  # 0.03 is nearer 0
    assert math.isclose(omega, 0.075, rel_tol=1e-6)
    back = from_gamepad(to_gamepad(U(-0.06, 0.0, -0.2)))
    assert all(
        math.isclose(a, b, rel_tol=1e-6) for a, b in zip(back, (-0.075, 0.0, -0.2), strict=True)
    )

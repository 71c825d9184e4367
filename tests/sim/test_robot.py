"""The Mini Cheetah's velocity tracking: filters, deadband, clipping, leash drag."""

from __future__ import annotations

import math

import pytest

from sim.config import RobotConfig
from sim.robot import Command, VelocityTracker
from sim.world import WorldStart
from tests.sim.common import make_world

A = 0.1  # the controller's filter coefficient per tick


def cascade_step(n: int) -> float:
    """Closed-form step response of two cascaded y += a (x - y) filters after n ticks."""
    b = 1 - A
    return 1 - (n + 1) * b**n + n * b ** (n + 1)


def test_step_response_lag_is_two_cascaded_filters():
    # The person stands 0.3 m behind: the leash stays slack, no drag.
    w = make_world(WorldStart(5.0, 5.0, 0.0, 4.7, 5.0))
    seen = {}
    for n in range(1, 81):
        w.step(0.002, Command(1.0, 0.0, 0.0))  # held, as control's 100 Hz stream holds it
        seen[n] = w.robot_velocity[0]
    for n in (1, 5, 17, 40, 80):
        assert seen[n] == pytest.approx(cascade_step(n), abs=1e-9)
    # Half the step after ~34 ms (17 ticks), not instantly and not after 100 ms.
    half = min(n for n, v in seen.items() if v >= 0.5)
    assert 15 <= half <= 19
    assert seen[80] > 0.99


def test_deadband_and_clipping():
    t = VelocityTracker(RobotConfig())
    t.set_command(Command(0.07, -0.074, 5.0))
    assert t.target == (0.0, 0.0, 2.5)
    t.set_command(Command(9.0, -9.0, -0.08))
    assert t.target == (3.0, -2.0, -0.08)


def test_taut_leash_drags_the_robot_below_its_command():
    w = make_world(WorldStart(5.0, 5.0, 0.0, 3.8, 5.0))
    for _ in range(1500):  # 3 s at 0.7 m/s with the person pulled behind
        w.step(0.002, Command(0.7, 0.0, 0.0))
    vx = w.robot_velocity[0]
    assert w.taut
    assert 0.5 < vx < 0.65  # about 0.8 of the command (the paper's alpha_x)


def test_turning_while_taut_is_slowed_more_than_walking():
    w = make_world(WorldStart(5.0, 5.0, 0.0, 3.8, 5.0))
    for _ in range(1500):
        w.step(0.002, Command(0.6, 0.0, 0.5))
    assert w.taut
    ratio = w.robot_velocity[2] / 0.5
    assert 0.45 < ratio < 0.75  # about the paper's alpha_theta = 0.6


def test_stale_command_times_out_to_a_stop():
    w = make_world(WorldStart(5.0, 5.0, 0.0, 4.7, 5.0))
    for _ in range(10):
        w.step(0.01, Command(0.5, 0.0, 0.0))  # 100 Hz commands, then silence
    assert w.robot_velocity[0] > 0.4
    w.step(0.09)
    assert w.robot_velocity[0] > 0.45  # within the 0.1 s timeout the robot keeps tracking
    assert w.command_timeouts == 0
    w.step(0.3)
    assert w.command_timeouts == 1
    assert abs(w.robot_velocity[0]) < 0.01
    assert math.isfinite(w.robot_pose[0])

"""The Mini Cheetah's velocity tracking as its locomotion controller does it (architecture §2,
mit-biomimetics/Cheetah-Software with `use_rc = 0`), plus what the real robot adds on top:
the drag of a taut leash and trotting-gait noise.

Command path, once per 2 ms controller tick:
  gamepad -> (vx, vy, omega) = (left[1], -left[0], -right[0]) -> 0.075 deadband ->
  clip to |vx| <= 3, |vy| <= 2, |omega| <= 2.5 -> two cascaded low-pass filters y += 0.1 (x - y).
The MPC/WBIC then tracks the filtered command; we take the tracked body velocity as the filtered
command reduced by the leash load (see `RobotConfig`) plus gait noise.

Stale input: the real controller would keep walking with the last stick values; the sim, like a
safe robot-side watchdog, sets the target to zero when no valid `interface` message has arrived
for `command_timeout` (0.1 s, ten missed 100 Hz commands), and the filters then decay the robot
to a stop. A command beyond the clip limits is clipped, as the controller does, and counted.
A gamepad with NaN never reaches the sim (runtime.node drops and counts it), so it counts as a
missing message.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from lcmtypes.gamepad_lcmt import gamepad_lcmt
from sim.config import RobotConfig
from sim.randomness import RandomStream


@dataclass(frozen=True)
class Command:
    """Body-frame velocity command [m/s, m/s, rad/s]."""

    vx: float = 0.0
    vy: float = 0.0
    omega: float = 0.0


def command_from_gamepad(msg: gamepad_lcmt) -> Command:
    """The controller's mapping: forward = left[1], lateral = -left[0], yaw rate = -right[0]."""
    return Command(
        float(msg.leftStickAnalog[1]),
        -float(msg.leftStickAnalog[0]),
        -float(msg.rightStickAnalog[0]),
    )


def gamepad_from_command(cmd: Command) -> gamepad_lcmt:
    """The inverse mapping (what a client such as control sends)."""
    msg = gamepad_lcmt()
    msg.leftStickAnalog = [-cmd.vy, cmd.vx]
    msg.rightStickAnalog = [-cmd.omega, 0.0]
    return msg


def _deadband_clip(value: float, deadband: float, limit: float) -> float:
    if -deadband < value < deadband:
        return 0.0
    return max(-limit, min(limit, value))


class VelocityTracker:
    """Deadband, clip and the two cascaded filters, ticked at the controller's 2 ms."""

    def __init__(self, cfg: RobotConfig) -> None:
        self.cfg = cfg
        self.target = (0.0, 0.0, 0.0)
        self.stage1 = [0.0, 0.0, 0.0]
        self.stage2 = [0.0, 0.0, 0.0]
        self.clipped = 0  # commands with an axis beyond the controller's limits

    def set_command(self, cmd: Command) -> None:
        c = self.cfg
        axes = ((cmd.vx, c.max_vx), (cmd.vy, c.max_vy), (cmd.omega, c.max_omega))
        self.clipped += any(abs(v) > limit for v, limit in axes)
        self.target = (
            _deadband_clip(cmd.vx, c.deadband, c.max_vx),
            _deadband_clip(cmd.vy, c.deadband, c.max_vy),
            _deadband_clip(cmd.omega, c.deadband, c.max_omega),
        )

    def tick(self) -> tuple[float, float, float]:
        """One controller tick; returns the filtered (vx, vy, omega) the MPC tracks."""
        a = self.cfg.filter_coeff
        for i in range(3):
            self.stage1[i] += a * (self.target[i] - self.stage1[i])
            self.stage2[i] += a * (self.stage1[i] - self.stage2[i])
        return self.stage2[0], self.stage2[1], self.stage2[2]


class GaitNoise:
    """Trot sway/surge at the gait frequency and Ornstein-Uhlenbeck velocity jitter, scaled by
    how fast the robot walks (a standing robot does not sway)."""

    TAU = 0.1  # correlation time of the jitter [s]

    def __init__(self, cfg: RobotConfig, rand: RandomStream, enabled: bool) -> None:
        self.cfg = cfg
        self.rand = rand
        self.enabled = enabled
        self.phase = 0.0
        self.jitter = [0.0, 0.0, 0.0]

    def sample(self, dt: float, speed: float) -> tuple[float, float, float, float, float]:
        """(dvx, dvy, domega, roll, pitch) for a robot walking at `speed` [m/s]."""
        if not self.enabled:
            return 0.0, 0.0, 0.0, 0.0, 0.0
        c = self.cfg
        activity = min(1.0, speed / 0.3)  # the gait's amplitude grows with the walking speed
        self.phase = (self.phase + 2 * math.pi * c.gait_frequency * dt) % (2 * math.pi)
        k = math.exp(-dt / self.TAU)
        g = math.sqrt(1 - k * k)
        stds = (c.velocity_noise, c.velocity_noise, c.yaw_rate_noise)
        for i in range(3):
            self.jitter[i] = k * self.jitter[i] + g * stds[i] * self.rand.normal()
        s, c2 = math.sin(self.phase), math.sin(2 * self.phase)
        return (
            activity * (c.gait_surge_speed * c2 + self.jitter[0]),
            activity * (c.gait_sway_speed * s + self.jitter[1]),
            activity * self.jitter[2],
            activity * c.gait_roll * s,
            activity * c.gait_pitch * c2,
        )


def loaded_velocity(
    cfg: RobotConfig,
    tracked: tuple[float, float, float],
    theta: float,
    tension: float,
    e_l: tuple[float, float],
) -> tuple[float, float, float]:
    """World velocity (vx, vy, omega) achieved under the leash load `tension` [N] pulling the
    robot back along -e_l (e_l = person -> robot unit vector)."""
    vx_b, vy_b, omega = tracked
    c, s = math.cos(theta), math.sin(theta)
    slip = 1.0 / (1.0 + tension / cfg.slip_force)
    vwx = slip * (c * vx_b - s * vy_b) - tension / cfg.drag_compliance * e_l[0]
    vwy = slip * (s * vx_b + c * vy_b) - tension / cfg.drag_compliance * e_l[1]
    return vwx, vwy, omega / (1.0 + tension / cfg.yaw_force)

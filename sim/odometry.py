"""Leg/IMU odometry as the Mini Cheetah's state estimator reports it (`state_estimator_lcmt`,
architecture §2): integrated from the measured body velocity and gyro yaw rate in its own frame,
which starts at p = 0, yaw = 0 when the sim starts (like a robot booting), with a speed scale
error, a gyro bias and noise, so it drifts away from the map pose."""

from __future__ import annotations

import math

from lcmtypes.state_estimator_lcmt import state_estimator_lcmt
from sim.config import OdometryConfig
from sim.randomness import RandomStream


def quat_from_rpy(roll: float, pitch: float, yaw: float) -> list[float]:
    """(w, x, y, z) for R = Rz(yaw) Ry(pitch) Rx(roll), Cheetah-Software's order."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return [
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ]


def rotation_from_rpy(roll: float, pitch: float, yaw: float) -> list[list[float]]:
    """R = Rz(yaw) Ry(pitch) Rx(roll) (body -> world), row-major."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]


class Odometry:
    def __init__(self, cfg: OdometryConfig, rand: RandomStream, noise: bool) -> None:
        self.cfg = cfg
        self.rand = rand
        self.noise = noise
        self.x = self.y = self.yaw = 0.0
        self.v_body = (0.0, 0.0)
        self.omega = 0.0

    def step(self, dt: float, v_body: tuple[float, float], omega: float) -> None:
        """Integrate the true body velocity as the estimator measures it."""
        c = self.cfg
        scale = 1.0 + c.speed_scale_error
        vx, vy, w = scale * v_body[0], scale * v_body[1], omega + c.yaw_rate_bias
        if self.noise:
            vx += c.velocity_noise * self.rand.normal()
            vy += c.velocity_noise * self.rand.normal()
            w += c.yaw_rate_noise * self.rand.normal()
        self.yaw = math.remainder(self.yaw + w * dt, 2 * math.pi)
        cy, sy = math.cos(self.yaw), math.sin(self.yaw)
        self.x += (cy * vx - sy * vy) * dt
        self.y += (sy * vx + cy * vy) * dt
        self.v_body, self.omega = (vx, vy), w

    def message(self, roll: float, pitch: float, height: float) -> state_estimator_lcmt:
        """The estimate with the gait's roll and pitch; vWorld = R vBody, omegaWorld =
        R omegaBody with R = R(rpy), all consistent with quat."""
        msg = state_estimator_lcmt()
        rot = rotation_from_rpy(roll, pitch, self.yaw)
        vx, vy = self.v_body
        w = self.omega
        msg.p = [self.x, self.y, height]
        msg.vBody = [vx, vy, 0.0]
        msg.vWorld = [r[0] * vx + r[1] * vy for r in rot]
        msg.rpy = [roll, pitch, self.yaw]
        msg.omegaBody = [0.0, 0.0, w]
        msg.omegaWorld = [r[2] * w for r in rot]
        msg.quat = quat_from_rpy(roll, pitch, self.yaw)
        return msg

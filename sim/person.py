"""The guided person (architecture §5): a body of mass m pulled by the leash tension F along
e_l, against a walking resistance, turning toward where the leash pulled a reaction delay ago.

Along the person's heading:
  m dv/dt = F cos(delta) - (F0 + b v + b_over max(0, v - v_comfortable)) (1 + steps + effort
            noise + hesitations),
with F0 = `breakaway` acting like static friction (the person stands until pulled harder than
F0, and stops when the pull goes away; during a random 1-2 s stop F0 grows by the hold force),
b = `resistance` and delta the angle between the leash and the heading. Sideways:
m dv_perp/dt = F sin(delta) + sway - b_lat v_perp. The walking speed is limited to `max_speed`.
In steady walking F = F0 + b v, which is the paper's tension regression F = beta1 (v . e_l) +
beta2; accelerations, steps, sway and the robot's gait spread the samples around it.

The heading turns toward the delayed leash direction plus a preferred offset (walking beside
the robot's track) and a slow random wander: this, not the dynamics along the leash, is what
makes a real person's position hard to predict a second ahead.
"""

from __future__ import annotations

import math
from collections import deque

from domain.se2 import wrap_angle
from sim.config import PersonConfig
from sim.randomness import RandomStream

WALKING_SPEED = 0.05  # above this the person counts as walking (sways, steps) [m/s]


class Person:
    """Velocity and heading dynamics; the position lives in a `collision.Body`."""

    def __init__(
        self, cfg: PersonConfig, heading: float, dt: float, rand: RandomStream, noise: bool
    ) -> None:
        self.cfg = cfg
        self.dt = dt
        self.rand = rand
        self.noise = noise
        self.heading = heading
        self.v_par = 0.0  # along the heading [m/s]
        self.v_perp = 0.0  # to the left of the heading [m/s]
        self.effort = 0.0  # OU walking-effort variation [-]
        self.phase = 0.0  # stride phase, two steps per 4 pi [rad]
        self.hesitating = 0.0  # time left in the current hesitation [s]
        self.stopping = 0.0  # time left in the current stop [s]
        self.wander = 0.0  # current random heading offset [rad]
        delay_ticks = max(1, round(cfg.reaction_delay / dt))
        self.leash_dirs: deque[float] = deque([heading] * delay_ticks, maxlen=delay_ticks)

    @property
    def velocity(self) -> tuple[float, float]:
        c, s = math.cos(self.heading), math.sin(self.heading)
        return c * self.v_par - s * self.v_perp, s * self.v_par + c * self.v_perp

    @property
    def speed(self) -> float:
        return math.hypot(self.v_par, self.v_perp)

    def step(self, tension: float, leash_dir: float) -> tuple[float, float]:
        """Advance by dt under the leash pull `tension` [N] toward world angle `leash_dir`;
        returns the world velocity to integrate."""
        c, dt = self.cfg, self.dt
        delayed = self.leash_dirs[0]
        self.leash_dirs.append(leash_dir)
        walking = self.v_par > WALKING_SPEED
        if self.noise:
            k = math.exp(-dt / c.wander_time)
            self.wander = (
                k * self.wander + math.sqrt(1 - k * k) * c.wander_angle * self.rand.normal()
            )
            self.stopping = max(0.0, self.stopping - dt)
            if walking and self.stopping == 0.0 and self.rand.uniform() < c.stop_rate * dt:
                self.stopping = c.stop_min_s + (c.stop_max_s - c.stop_min_s) * self.rand.uniform()
        if tension > 0.0:  # only a pulling leash tells the person where to go
            target = delayed + c.walk_offset + self.wander
            self.heading = wrap_angle(
                self.heading + wrap_angle(target - self.heading) * dt / c.turn_time_constant
            )
        scale = 1.0
        sway = 0.0
        if self.noise:
            k = math.exp(-dt / 0.5)
            self.effort = (
                k * self.effort + math.sqrt(1 - k * k) * c.resistance_noise * self.rand.normal()
            )
            self.hesitating = max(0.0, self.hesitating - dt)
            if walking:
                # A stride is two steps: the phase runs over 4 pi so that the sway, one per
                # stride, goes left and right (wrapped at 2 pi it only ever pushed left).
                self.phase = (self.phase + 2 * math.pi * c.step_frequency * dt) % (4 * math.pi)
                sway = c.sway_force * math.sin(0.5 * self.phase)
                if self.hesitating == 0.0 and self.rand.uniform() < c.hesitation_rate * dt:
                    self.hesitating = c.hesitation_duration
            hesitation = c.hesitation_strength if self.hesitating > 0.0 else 0.0
            scale = max(0.2, 1.0 + c.step_surge * math.sin(self.phase) + self.effort + hesitation)
        delta = wrap_angle(leash_dir - self.heading)
        pull = tension * math.cos(delta)
        # Along the heading: Coulomb-like breakaway plus viscous resistance.
        breakaway = c.breakaway * scale + (c.stop_hold_force if self.stopping > 0.0 else 0.0)
        if abs(self.v_par) < 1e-6 and abs(pull) <= breakaway:
            self.v_par = 0.0
        else:
            sign = math.copysign(1.0, self.v_par if abs(self.v_par) >= 1e-6 else pull)
            over = max(0.0, abs(self.v_par) - c.comfortable_speed) * sign
            resist = (
                sign * breakaway
                + c.resistance * scale * self.v_par
                + c.overspeed_resistance * scale * over
            )
            v_new = self.v_par + (pull - resist) * dt / c.mass
            # Friction stops the person; it never drives them backwards.
            self.v_par = 0.0 if v_new * self.v_par < 0.0 else v_new
            self.v_par = max(-c.max_speed, min(c.max_speed, self.v_par))
        side = tension * math.sin(delta) + sway
        self.v_perp += (side - c.lateral_resistance * self.v_perp) * dt / c.mass
        return self.velocity

    def stop_along(self, blocked_x: bool, blocked_y: bool) -> None:
        """A wall stopped the body: drop the velocity components into it."""
        vx, vy = self.velocity
        vx = 0.0 if blocked_x else vx
        vy = 0.0 if blocked_y else vy
        ch, sh = math.cos(self.heading), math.sin(self.heading)
        self.v_par = ch * vx + sh * vy
        self.v_perp = -sh * vx + ch * vy

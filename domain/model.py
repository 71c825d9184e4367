"""The hybrid robot-leash-person model (architecture §3; Xiao et al., ICRA 2021, section IV).

q = (x, y, theta, phi, l): robot position and heading, the person's bearing in the robot body
frame, the robot-person distance (l <= l0). u = (vx, vy, omega): body-frame velocity command.
e_l = (cos(theta - phi), sin(theta - phi)) points from the person to the robot, so the person
is at x_h = x - l e_l. Write psi = theta - phi.

Taut (l = l0): the person walks along the leash; the robot's velocity is discounted by the
person's drag (alpha_x, alpha_y, alpha_theta) and only the part of its motion perpendicular to
the leash turns the leash:  psi_dot = alpha_phi (e_l x v_W) / l0.
A person who walks at an angle delta to the leash (`walk_offset`, left positive; 0 in the
paper's model, estimated online by planning/person_walk.py) also turns it by their own sideways
speed: psi_dot = (alpha_phi (e_l x v_W) - tan(delta) (alpha v_W) . e_l) / l0. Pulled straight,
such a person settles beside the robot's track, l0 sin(delta) to the side.
Slack (l < l0): the person stands still and the robot moves freely:
l_dot = v_W . e_l, psi_dot = (e_l x v_W) / l. In both modes phi_dot = theta_dot - psi_dot.

The paper prints |e_l x v| (losing the sign) and divides by l0 in slack mode; both equations
here are derived from the geometry instead. With alpha_phi equal to alpha_x = alpha_y (the
paper's identified values) the taut person moves exactly along the leash.

Every function is written once over components and works on floats, numpy arrays (batched, for
identification and prediction) and CasADi SX/MX (for the planner), so the model is defined in
one place.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, NamedTuple

import casadi as ca
import numpy as np

from lcmtypes.hybrid_state_lcmt import hybrid_state_lcmt

SLACK = hybrid_state_lcmt.SLACK  # the leash modes, defined with the messages that carry them
TAUT = hybrid_state_lcmt.TAUT
MODE_NAMES = {SLACK: "slack", TAUT: "taut"}


class Q(NamedTuple):
    """Generalised coordinates, by name."""

    x: Any
    y: Any
    theta: Any
    phi: Any
    l: Any


class U(NamedTuple):
    """Body-frame velocity command, by name."""

    vx: Any
    vy: Any
    omega: Any


@dataclass(frozen=True)
class ModelParams:
    """Parameters of the hybrid model; defaults are the paper's identified values."""

    alpha: tuple[float, float, float, float] = (0.8, 0.8, 0.6, 0.8)  # [-] x, y, theta, phi
    beta1: float = 109.8  # tension slope [N*s/m]
    beta2: float = 15.85  # tension offset [N]
    sigma: float = 15.06  # tension band half-width, the planner's force bound [N]
    f_bar: float = 12.0  # taut/slack tension threshold [N]
    leash_length: float = 1.2  # l0, robot-to-person centre distance when taut [m]
    robot_radius: float = 0.2  # robot footprint radius [m]
    person_radius: float = 0.2  # person footprint radius [m]
    max_speed: float = 1.0  # guiding speed limit |v| [m/s]
    max_lateral_speed: float = 0.4  # |vy| [m/s]
    max_yaw_rate: float = 1.2  # |omega| [rad/s]
    min_leash: float = 0.5  # the robot never comes closer to the person than this [m]
    # Taut, the person may trail up to this much beyond l0: leash and arm give under the pull
    # (the top of the tension band at full speed, ~140 N, over ~450 N/m) [m]
    max_stretch: float = 0.3
    # The person walks this angle to the left of the leash's pull (right if negative) [rad]
    walk_offset: float = 0.0

    def __post_init__(self) -> None:
        if len(self.alpha) != 4 or not all(0.0 <= a <= 1.5 for a in self.alpha):
            raise ValueError(f"alpha must be 4 values in [0, 1.5], got {self.alpha}")
        if self.leash_length <= self.min_leash:
            raise ValueError("leash_length must exceed min_leash")
        if self.max_stretch < 0.0:
            raise ValueError("max_stretch must be >= 0")
        if isinstance(self.walk_offset, int | float) and not abs(self.walk_offset) < 1.0:
            raise ValueError(f"walk_offset must be within (-1, 1) rad, got {self.walk_offset}")

    @property
    def system_length(self) -> float:
        """Taut length of the robot-leash-person pair, footprint to footprint [m]."""
        return self.leash_length + self.robot_radius + self.person_radius


def _lib(*values: Any) -> Any:
    """casadi for symbolic arguments, numpy otherwise."""
    return ca if any(isinstance(v, ca.SX | ca.MX | ca.DM) for v in values) else np


def leash_unit(theta: Any, phi: Any) -> tuple[Any, Any]:
    """e_l, the unit vector from the person to the robot."""
    m = _lib(theta, phi)
    psi = theta - phi
    return m.cos(psi), m.sin(psi)


def person_position(q: Q) -> tuple[Any, Any]:
    """x_h = x - l e_l."""
    ex, ey = leash_unit(q.theta, q.phi)
    return q.x - q.l * ex, q.y - q.l * ey


def world_velocity(theta: Any, vx: Any, vy: Any) -> tuple[Any, Any]:
    """v_W = R(theta) (vx, vy)."""
    m = _lib(theta, vx, vy)
    c, s = m.cos(theta), m.sin(theta)
    return c * vx - s * vy, s * vx + c * vy


def _cross(ax: Any, ay: Any, bx: Any, by: Any) -> Any:
    return ax * by - ay * bx


def taut_rates(q: Q, u: U, p: ModelParams) -> Q:
    ax, ay, ath, aphi = p.alpha
    vwx, vwy = world_velocity(q.theta, u.vx, u.vy)
    ex, ey = leash_unit(q.theta, q.phi)
    theta_dot = ath * u.omega
    sideways = _lib(q.theta, p.walk_offset).tan(p.walk_offset) * (ax * vwx * ex + ay * vwy * ey)
    psi_dot = (aphi * _cross(ex, ey, vwx, vwy) - sideways) / p.leash_length
    return Q(ax * vwx, ay * vwy, theta_dot, theta_dot - psi_dot, 0.0 * q.l)


def slack_rates(q: Q, u: U, p: ModelParams) -> Q:
    del p  # the slack robot moves freely; no parameter enters
    vwx, vwy = world_velocity(q.theta, u.vx, u.vy)
    ex, ey = leash_unit(q.theta, q.phi)
    psi_dot = _cross(ex, ey, vwx, vwy) / q.l
    return Q(vwx, vwy, u.omega, u.omega - psi_dot, vwx * ex + vwy * ey)


def rates(q: Q, u: U, mode: Any, p: ModelParams) -> Q:
    """q_dot in the given mode; `mode` may be 0/1, a numpy array of modes, or symbolic."""
    taut, slack = taut_rates(q, u, p), slack_rates(q, u, p)
    if isinstance(mode, int | bool | np.integer):
        return taut if mode == TAUT else slack
    return Q(*(mode * a + (1 - mode) * b for a, b in zip(taut, slack, strict=True)))


def leash_speed(q: Q, robot_vx_world: Any, robot_vy_world: Any) -> Any:
    """v . e_l: the robot's speed away from the person along the leash [m/s]."""
    ex, ey = leash_unit(q.theta, q.phi)
    return robot_vx_world * ex + robot_vy_world * ey


def tension_model(q: Q, u: U, p: ModelParams) -> Any:
    """F_MSE = beta1 (v . e_l) + beta2 with v the (taut-discounted) robot world velocity."""
    r = taut_rates(q, u, p)
    return p.beta1 * leash_speed(q, r.x, r.y) + p.beta2


def next_mode(mode: int, l: float, v_along: float, tension: float, p: ModelParams) -> int:
    """The guards of architecture §3.

    slack -> taut when l has reached l0 while the robot moves away and the tension reaches
    F_bar; taut -> slack when the robot moves toward the person or the tension falls below it.
    """
    if mode == SLACK:
        reached = l >= p.leash_length - 1e-9
        return TAUT if reached and v_along >= 0.0 and tension >= p.f_bar else SLACK
    return SLACK if v_along < 0.0 or tension < p.f_bar else TAUT


def rk4(f: Any, x: Any, dt: Any) -> Any:
    """One classical Runge-Kutta step of x' = f(x); numeric or symbolic alike (the MPC's
    multiple shooting and the numeric prediction integrate the model the same way)."""
    k1 = f(x)
    k2 = f(x + 0.5 * dt * k1)
    k3 = f(x + 0.5 * dt * k2)
    k4 = f(x + dt * k3)
    return x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


def rk4_step(q: np.ndarray, u: np.ndarray, mode: int, dt: float, p: ModelParams) -> np.ndarray:
    """q after dt in a fixed mode (no guards)."""
    return rk4(lambda s: np.array(rates(Q(*s), U(*u), mode, p), dtype=float), q, dt)


def step(q: np.ndarray, u: np.ndarray, mode: int, dt: float, p: ModelParams) -> tuple:
    """Advance the hybrid model by dt (numeric prediction): RK4 in the current mode, then the
    guards with the model's own tension. Returns (q_next, mode_next, tension)."""
    q = np.asarray(q, dtype=float)
    u = np.asarray(u, dtype=float)
    qs = Q(*q)
    vwx, vwy = world_velocity(qs.theta, u[0], u[1])
    v_along = float(leash_speed(qs, vwx, vwy))
    extended = q[4] >= p.leash_length - 1e-9
    tension = float(tension_model(qs, U(*u), p)) if extended else 0.0
    mode = next_mode(mode, q[4], v_along, tension, p)
    q_next = rk4_step(q, u, mode, dt, p)
    if mode == TAUT:
        q_next[4] = p.leash_length
    q_next[4] = min(q_next[4], p.leash_length)
    return q_next, mode, (tension if mode == TAUT else 0.0)


def casadi_rates(p: ModelParams) -> ca.Function:
    """f(q, u, s, delta) -> q_dot as a CasADi Function, s in [0, 1] blending slack (0) and taut
    (1), delta the person's walk offset (an input: the planner sets it at every solve; p's own
    `walk_offset` is not used)."""
    q = ca.SX.sym("q", 5)
    u = ca.SX.sym("u", 3)
    s = ca.SX.sym("s")
    delta = ca.SX.sym("walk_offset")
    qd = rates(Q(*ca.vertsplit(q)), U(*ca.vertsplit(u)), s, replace(p, walk_offset=delta))
    return ca.Function(
        "hybrid_rates", [q, u, s, delta], [ca.vertcat(*qd)], ["q", "u", "s", "delta"], ["qdot"]
    )


def casadi_tension(p: ModelParams) -> ca.Function:
    q = ca.SX.sym("q", 5)
    u = ca.SX.sym("u", 3)
    f = tension_model(Q(*ca.vertsplit(q)), U(*ca.vertsplit(u)), p)
    return ca.Function("tension_model", [q, u], [f], ["q", "u"], ["F"])


def casadi_person(p: ModelParams) -> ca.Function:
    del p
    q = ca.SX.sym("q", 5)
    xh, yh = person_position(Q(*ca.vertsplit(q)))
    return ca.Function("person_position", [q], [ca.vertcat(xh, yh)], ["q"], ["xh"])

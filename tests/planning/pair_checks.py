"""Independent checks of a GlobalPath for the planning tests: clearances read straight from
the grid's distance field (not through planning.footprint), and the person's motion replayed
through domain.model's hybrid rates."""

from __future__ import annotations

import numpy as np

from domain.model import TAUT, ModelParams, Q, U, person_position, rates
from domain.occupancy_map import OccupancyGrid


def persons(waypoints: np.ndarray) -> np.ndarray:
    return np.column_stack(person_position(Q(*waypoints.T)))


def min_clearances(grid: OccupancyGrid, waypoints: np.ndarray) -> tuple[float, float, float]:
    """(robot, person, leash) smallest blocked distance [m] over the waypoints; the leash is
    sampled every 2 cm between robot and person."""
    h = persons(waypoints)
    robot = grid.distance_at(waypoints[:, 0], waypoints[:, 1], blocked=True).min()
    person = grid.distance_at(h[:, 0], h[:, 1], blocked=True).min()
    t = np.linspace(0.0, 1.0, 61)[:, None]
    leash = np.inf
    for r, p in zip(waypoints[:, :2], h, strict=True):
        pts = p + t * (r - p)
        leash = min(leash, grid.distance_at(pts[:, 0], pts[:, 1], blocked=True).min())
    return float(robot), float(person), float(leash)


def replay_person_error(waypoints: np.ndarray, modes: np.ndarray, p: ModelParams) -> float:
    """Largest gap [m] between each waypoint's person and the person domain.model predicts when
    the robot walks straight from the previous waypoint in the planned mode (RK4, yaw held)."""
    worst = 0.0
    for k in range(len(waypoints) - 1):
        q = waypoints[k].astype(float).copy()
        mode = int(modes[k])
        dr = waypoints[k + 1, :2] - q[:2]
        v_world = dr / (p.alpha[0] if mode == TAUT else 1.0)  # taut commands are discounted
        c, s = np.cos(q[2]), np.sin(q[2])
        u = np.array([c * v_world[0] + s * v_world[1], -s * v_world[0] + c * v_world[1], 0.0])
        n, dt = 20, 1.0 / 20

        def f(state: np.ndarray, u: np.ndarray = u, mode: int = mode) -> np.ndarray:
            return np.array(rates(Q(*state), U(*u), mode, p), dtype=float)

        for _ in range(n):
            k1 = f(q)
            k2 = f(q + 0.5 * dt * k1)
            k3 = f(q + 0.5 * dt * k2)
            k4 = f(q + dt * k3)
            q = q + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        predicted = np.array(person_position(Q(*q)), dtype=float)
        planned = persons(waypoints[k + 1 : k + 2])[0]
        worst = max(worst, float(np.hypot(*(predicted - planned))))
    return worst

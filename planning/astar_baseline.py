"""The paper's global planner, kept as the baseline (architecture §4; Xiao et al. ICRA 2021,
section V-A): A* over the lattice (x, y, phi) with steps dx = +-0.5 m, dy = +-0.25 m,
dphi = +-pi/8, cost g = sum ||dx~||^2 over the steps, heuristic
||x - x_g||^2 + ||y - y_g||^2 + ||phi - phi_g||^2 + lambda (1 - cos(theta - theta_g)).

The pair is taut throughout (the paper's A* has no slack): theta comes from the taut model,
theta = psi + phi with psi the leash direction, which a straight robot step turns along the
tractrix tan(gamma/2) = tan(gamma0/2) exp(-s / l0), gamma the leash's angle to the step. Like
the OMPL planner it checks the robot, the person and the leash (planning/footprint.py) and keeps
the robot's pull within max_pull_angle of the leash. The lattice is anchored at the start, and
the search ends when the robot is within half a step of its goal (x, y), wherever the tractrix
has left the person; psi is carried by the node (first arrival wins), so the search is
complete only over the lattice, as in the paper. Same interface as `plan_global`; a goal without
a heading drops the heuristic's heading term and aims the robot l0 beyond the person goal on
the line from the start. Budget: cfg.max_expansions, and cfg.time_limit in real-time mode.
"""

from __future__ import annotations

import heapq
import itertools
import math
import time
from collections.abc import Sequence

import numpy as np

from domain.model import TAUT, ModelParams
from domain.occupancy_map import OccupancyGrid
from domain.se2 import wrap_angle
from planning.footprint import Footprint
from planning.global_planner import (
    STATUS_GOAL_IN_COLLISION,
    STATUS_OK,
    STATUS_START_INVALID,
    STATUS_UNREACHABLE,
    GlobalPath,
    GlobalPlannerConfig,
    PersonGoal,
    endpoint_problem,
    failed,
    path_times,
    person_pose,
    robot_goal,
    to_waypoints,
)

STEP_X = 0.5  # lattice step in x [m] (paper)
STEP_Y = 0.25  # lattice step in y [m] (paper)
STEP_PHI = math.pi / 8  # lattice step in phi [rad] (paper)
HEADING_WEIGHT = 1.0  # lambda of the heuristic's heading term [-]
N_PHI = round(2 * math.pi / STEP_PHI)
MOVES = [(dx, dy, 0) for dx in (-1, 0, 1) for dy in (-1, 0, 1) if dx or dy] + [
    (0, 0, 1),
    (0, 0, -1),
]
NAME = "astar (paper)"


def tractrix_psi(psi0: float, heading: float, s: float, l0: float) -> float:
    """Leash direction after the robot moves s straight along `heading`, the person pulled."""
    gamma0 = wrap_angle(psi0 - heading)
    return heading + 2.0 * math.atan(math.tan(0.5 * gamma0) * math.exp(-s / l0))


class _Lattice:
    def __init__(self, fp: Footprint, params: ModelParams, config: GlobalPlannerConfig) -> None:
        self.fp = fp
        self.l0 = params.leash_length
        self.max_pull = config.max_pull_angle

    def pose_slack(self, rx: float, ry: float, psi: float) -> float:
        l0 = self.l0
        return self.fp.pair_slack(rx - l0 * math.cos(psi), ry - l0 * math.sin(psi), rx, ry)

    def step(self, rx: float, ry: float, psi: float, dx: float, dy: float) -> float | None:
        """psi after the robot steps (dx, dy) pulling the person, or None when blocked."""
        heading = math.atan2(dy, dx)
        if abs(wrap_angle(psi - heading)) > self.max_pull:
            return None
        length = math.hypot(dx, dy)
        fp = self.fp
        s = 0.0
        while True:
            p = tractrix_psi(psi, heading, s, self.l0)
            slack = self.pose_slack(rx + s / length * dx, ry + s / length * dy, p)
            if slack < 0.0:
                return None
            if s >= length:
                return p
            # Robot and person move at most the robot's step; the leash turns less.
            s = min(s + max(slack + 0.5 * fp.step, fp.step), length)

    def samples(self, rx, ry, psi, dx, dy, spacing: float) -> list[tuple]:
        heading = math.atan2(dy, dx)
        length = math.hypot(dx, dy)
        n = max(1, math.ceil(length / spacing))
        out = []
        for i in range(n):
            s = i / n * length
            p = tractrix_psi(psi, heading, s, self.l0)
            x, y = rx + s / length * dx, ry + s / length * dy
            out.append((x, y, x - self.l0 * math.cos(p), y - self.l0 * math.sin(p), TAUT))
        return out


def astar_baseline(
    grid: OccupancyGrid,
    q_start: np.ndarray,
    goal: PersonGoal,
    params: ModelParams,
    config: GlobalPlannerConfig,
    *,
    avoid: Sequence[tuple[float, float, float]] = (),
    realtime: bool = False,
) -> GlobalPath:
    """The paper's A* from q_start toward the person goal, same interface as plan_global."""
    t0 = time.perf_counter()
    fp = Footprint(grid, params, config.margin, config.leash_clearance, avoid)
    q_start = np.asarray(q_start, dtype=float).reshape(-1)
    heading_weight = HEADING_WEIGHT
    if goal.theta is None:
        px, py, _ = person_pose(q_start) if q_start.shape == (5,) else (0.0, 0.0, 0.0)
        theta, heading_weight = math.atan2(goal.y - py, goal.x - px), 0.0
    else:
        theta = goal.theta
    goal_q = robot_goal(goal.x, goal.y, theta, params)
    if problem := endpoint_problem(fp, q_start, "start"):
        return failed(STATUS_START_INVALID, problem, NAME, t0)
    if abs(q_start[4] - params.leash_length) > 1e-6:
        return failed(STATUS_START_INVALID, "the taut-only A* needs a taut start", NAME, t0)
    if problem := endpoint_problem(fp, goal_q, "goal"):
        return failed(STATUS_GOAL_IN_COLLISION, problem, NAME, t0)
    lattice = _Lattice(fp, params, config)
    x0, y0, th0, phi0, _ = (float(v) for v in q_start)
    xg, yg, thg, phig, _ = (float(v) for v in goal_q)

    def h(x: float, y: float, phi: float, theta: float) -> float:
        return (
            (x - xg) ** 2
            + (y - yg) ** 2
            + wrap_angle(phi - phig) ** 2
            + heading_weight * (1.0 - math.cos(theta - thg))
        )

    start = (0, 0, 0)
    psi_of = {start: th0 - phi0}  # the taut model's leash direction carried by each node
    g_of = {start: 0.0}
    parent: dict[tuple, tuple | None] = {start: None}
    tie = itertools.count()
    open_heap = [(h(x0, y0, phi0, th0), next(tie), start)]
    closed = set()
    reached = None
    deadline = t0 + config.time_limit if realtime else math.inf
    while open_heap:
        if time.perf_counter() > deadline:
            reason = f"A* stopped at the time limit {config.time_limit:.2f} s"
            return failed(STATUS_UNREACHABLE, reason, NAME, t0)
        if len(closed) >= config.max_expansions:
            reason = f"A* stopped after {config.max_expansions} expansions"
            return failed(STATUS_UNREACHABLE, reason, NAME, t0)
        _, _, node = heapq.heappop(open_heap)
        if node in closed:
            continue
        closed.add(node)
        ix, iy, ip = node
        x, y = x0 + ix * STEP_X, y0 + iy * STEP_Y
        if abs(x - xg) <= 0.5 * STEP_X and abs(y - yg) <= 0.5 * STEP_Y:
            reached = node
            break
        psi = psi_of[node]
        for mx, my, mp in MOVES:
            nxt = (ix + mx, iy + my, (ip + mp) % N_PHI)
            if nxt in closed:
                continue
            if mp:
                new_psi = psi  # turning in place: omega alone does not move the leash
                cost = STEP_PHI**2
            else:
                new_psi = lattice.step(x, y, psi, mx * STEP_X, my * STEP_Y)
                if new_psi is None:
                    continue
                cost = (mx * STEP_X) ** 2 + (my * STEP_Y) ** 2
            g = g_of[node] + cost
            if g >= g_of.get(nxt, math.inf):
                continue
            g_of[nxt], psi_of[nxt], parent[nxt] = g, new_psi, node
            nphi = phi0 + nxt[2] * STEP_PHI
            nx, ny = x0 + nxt[0] * STEP_X, y0 + nxt[1] * STEP_Y
            heapq.heappush(open_heap, (g + h(nx, ny, nphi, new_psi + nphi), next(tie), nxt))
    if reached is None:
        return failed(STATUS_UNREACHABLE, "A* exhausted the lattice: no taut path", NAME, t0)

    chain = []
    node = reached
    while node is not None:
        chain.append(node)
        node = parent[node]
    chain.reverse()
    samples = []
    for a, b in itertools.pairwise(chain):
        xa, ya = x0 + a[0] * STEP_X, y0 + a[1] * STEP_Y
        dx, dy = (b[0] - a[0]) * STEP_X, (b[1] - a[1]) * STEP_Y
        if dx or dy:
            samples += lattice.samples(xa, ya, psi_of[a], dx, dy, config.waypoint_spacing)
    end = chain[-1]
    xe, ye, pe = x0 + end[0] * STEP_X, y0 + end[1] * STEP_Y, psi_of[end]
    samples.append(
        (
            xe,
            ye,
            xe - params.leash_length * math.cos(pe),
            ye - params.leash_length * math.sin(pe),
            TAUT,
        )
    )
    if len(samples) < 2:
        samples.insert(0, samples[0])
    waypoints, modes, length = to_waypoints(samples)
    times = path_times(waypoints, modes, config)
    plan_ms = (time.perf_counter() - t0) * 1e3
    t_end = float(times[-1])
    return GlobalPath(STATUS_OK, "", NAME, waypoints, modes, length, plan_ms, times, t_end, t_end)

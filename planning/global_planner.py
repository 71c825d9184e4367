"""OMPL global planner for the robot-leash-person pair (DESIGN section 4, issue 5).

Formulation: geometric planning over v = (x_h, y_h, psi, l), the person's position, the leash
direction psi = theta - phi and the robot-person distance (robot at x_h + l e_l), with edges
that are exact motions of the hybrid model of `core.model`, so the waypoints replay through it:
- taut: the person walks along the leash toward the robot, so the leash points along the
  person's velocity and the robot sits l0 ahead on the person's path tangent. A robot velocity
  at angle beta to the leash bends the person's path with curvature tan(beta) / l0; with the
  guiding limit |beta| <= max_pull_angle the taut person moves like a Dubins car of radius
  l0 / tan(max_pull_angle). Between two taut vertices an edge may be that Dubins curve of the
  person (OMPL's DubinsStateSpace), the robot on its offset: the person cuts the corners.
- slack: the person stands still and the robot walks freely inside the leash disk (l >= the
  model's min_leash). The other edge kind is: slack robot move to the pull start, straight taut
  pull of the person, slack robot move to the next vertex; a blocked robot move may tuck in
  toward the person on the way round. That is how the pair passes the side doorway of
  `paper_doorway`: pull the person beside the doorway, slack while the robot steps round into
  the doorway, then pull the person straight up through it.
`taut_only` (a rigid guide: the leash never goes slack) keeps only taut vertices and Dubins edges.
Vertices sample l up to above l0 (l >= l0 means taut) so a share of them is taut. Validity:
planning/footprint.py (robot disk, person disk, leash segment, sphere-traced along every edge).
The edges are directed (the person only moves toward the robot); OMPL's own path simplifier
splits edges at interpolated states, which is only sound for straight-line motions, so a
greedy vertex shortcut that checks every edge it makes replaces it.

Chosen by measurement (paper_doorway full mission, time limit 0.5 s, 2 cores shared by 7
sessions, load 3.5-6; bench/global_planning.py and throw-away variants of this module):
- state space: planning in OMPL's DubinsStateSpace directly: 0/5 solved (RRT-Connect's goal
  tree cannot grow: it interpolates forward Dubins curves from the goal); taut vertices only
  (x_h, y_h, psi) with these edges: 15/20, p50 174 ms; with slack vertices (this one): 19/20,
  p50 107 ms. Share of taut samples ~0 (0.001) / 0.15 / 1/3: 35/40, 37/40, 37/40 solved,
  p50 73 / 100 / 146 ms; 0.15 kept (taut vertices give Dubins edges: fewer stops).
- planner (first solution; bench/global_planning.py, 2 x 20 runs, load 2.6): RRT-Connect
  37/40 solved, p50 45-100 ms, p95 283 ms; BIT* 29/40 (p50 72-129 ms); RRT* 10/20 (36 ms);
  PRM* 0/8 in 3 s (its roadmap is undirected, wrong for these edges). RRT-Connect is the
  default.
- margin d: 0.10 m leaves the person 0.30 m of the 1.0 m doorway and solves 9/20 (4/20 at
  load 6); 0.05 m (plus the footprint's 0.05 m discretisation pad) 37/40; 0.05 m is the default.
- kinodynamic instead (ompl.control RRT over (x, y, theta, phi, l, mode), core.model.step as
  the propagator, controls (vx, vy, omega) in the model's bounds, ~1.5k propagations/s):
  paper_doorway leg 1 3/3 solved in 670-830 ms (this planner: 3-5 ms), full mission 0/2 in
  10 s. Geometric with exact model edges is kept.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou
from scipy import ndimage

from core.model import SLACK, TAUT, ModelParams, Q, person_position
from core.occupancy_map import OccupancyGrid
from core.se2 import wrap_angle
from planning.footprint import Footprint

STATUS_OK = 0
STATUS_GOAL_IN_COLLISION = 2
STATUS_UNREACHABLE = 3
STATUS_START_INVALID = 4

PLANNERS = {
    "rrtconnect": og.RRTConnect,
    "rrtstar": og.RRTstar,
    "bitstar": og.BITstar,
}

_DUBINS, _REPOSITION_PULL = 1, 2
# Vertices sample l in [min_leash, l0 + TAUT_SHARE/(1-TAUT_SHARE) (l0 - min_leash)], l >= l0
# meaning taut, so that a share of the sampled vertices is taut and Dubins edges can join them.
TAUT_SHARE = 0.15
TUCK = 0.1  # how far beyond min_leash a tucked-in slack robot passes its person [m]
OMPL_SEED = 1  # OMPL has one global RNG: seeded at import, a process's plans repeat

ou.setLogLevel(ou.LOG_WARN)
ou.RNG.setSeed(OMPL_SEED)


@dataclass(frozen=True)
class GlobalPlannerConfig:
    planner: str = "rrtconnect"  # one of PLANNERS
    time_limit: float = 0.5  # the whole plan, search and simplification [s]
    simplify_time: float = 0.05  # of which the path shortcutting may use [s]
    margin: float = 0.05  # clearance d beyond the robot and person radii [m]
    leash_clearance: float = 0.05  # clearance of the leash line from walls [m]
    waypoint_spacing: float = 0.25  # robot path distance between waypoints [m]
    max_pull_angle: float = math.pi / 4  # taut: |angle robot velocity - leash| [rad]
    taut_only: bool = False  # a rigid guide: the leash never goes slack

    def __post_init__(self) -> None:
        if self.planner not in PLANNERS:
            raise ValueError(f"planner must be one of {sorted(PLANNERS)}, got {self.planner!r}")
        if self.time_limit <= 0.0 or not 0.0 <= self.simplify_time < self.time_limit:
            raise ValueError("need time_limit > 0 and 0 <= simplify_time < time_limit")
        if not 0.0 < self.max_pull_angle < math.pi / 2:
            raise ValueError("max_pull_angle must be in (0, pi/2)")
        if self.margin < 0.0 or self.leash_clearance < 0.0 or self.waypoint_spacing <= 0.0:
            raise ValueError("margin, leash_clearance >= 0 and waypoint_spacing > 0 required")


@dataclass(frozen=True)
class GlobalPath:
    status: int  # global_path_lcmt.status: 0 ok, 2 goal in collision, 3 unreachable, 4 start
    reason: str  # why it failed; on success a note (e.g. a reduced margin) or ""
    planner: str
    waypoints: np.ndarray  # (N, 5) rows q = (x, y, theta, phi, l), start to goal
    modes: np.ndarray  # (N,) planned leash mode from each waypoint on, 0 slack / 1 taut
    length: float  # robot path length [m]
    plan_time_ms: float

    @property
    def ok(self) -> bool:
        return self.status == STATUS_OK


def robot_goal(person_goal_x: float, person_goal_y: float, theta: float, params: ModelParams):
    """The robot's goal q for a person goal: l0 ahead of the person along theta, phi 0, taut."""
    l0 = params.leash_length
    return np.array(
        [
            person_goal_x + l0 * math.cos(theta),
            person_goal_y + l0 * math.sin(theta),
            theta,
            0.0,
            l0,
        ]
    )


def failed(status: int, reason: str, planner: str, t0: float) -> GlobalPath:
    return GlobalPath(
        status,
        reason,
        planner,
        np.zeros((0, 5)),
        np.zeros(0, dtype=np.int8),
        0.0,
        (time.perf_counter() - t0) * 1e3,
    )


def wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def person_pose(q: np.ndarray) -> tuple[float, float, float]:
    """(x_h, y_h, psi) of a configuration q = (x, y, theta, phi, l)."""
    xh, yh = person_position(Q(*q))
    return float(xh), float(yh), float(q[2] - q[3])


def endpoint_problem(fp: Footprint, q: np.ndarray, what: str) -> str:
    """Why the configuration q is not valid, or '' when it is."""
    if q.shape != (5,) or not np.all(np.isfinite(q)):
        return f"{what} is not a finite 5-vector"
    px, py, _ = person_pose(q)
    problems = []
    if fp.robot_slack(q[0], q[1]) < 0.0:
        problems.append(f"robot clearance {fp.distance(q[0], q[1]):.2f} m")
    if fp.person_slack(px, py) < 0.0:
        problems.append(f"person clearance {fp.distance(px, py):.2f} m")
    if not problems and fp.leash_slack(px, py, q[0], q[1]) < 0.0:
        problems.append("leash crosses an obstacle")
    if not problems:
        return ""
    need = f"(need {fp.robot_threshold:.2f} / {fp.person_threshold:.2f} m)"
    return f"{what} in collision: {', '.join(problems)} {need}"


def relaxed_for_start(
    grid: OccupancyGrid, params: ModelParams, config: GlobalPlannerConfig, q: np.ndarray
) -> tuple[Footprint | None, str]:
    """A Footprint with the margin the start q still has (None when even the bare footprints
    or the leash collide there), and a note saying so."""
    bare = Footprint(grid, params, 0.0, config.leash_clearance)
    if endpoint_problem(bare, q, "start"):
        return None, ""
    px, py, _ = person_pose(q)
    left = min(bare.robot_slack(q[0], q[1]), bare.person_slack(px, py))
    margin = max(0.0, left - 1e-6)
    note = f"start inside the clearance margin: planned with d = {margin:.3f} m"
    return Footprint(grid, params, margin, config.leash_clearance), note


def same_component(field: np.ndarray, threshold: float, fp_grid: OccupancyGrid, a, b) -> bool:
    """Whether cells a and b (world points) are connected through cells clear of `threshold`."""
    labels, _ = ndimage.label(field >= threshold)
    (ra, rb), (ca, cb) = fp_grid.world_to_cell(np.array([a[0], b[0]]), np.array([a[1], b[1]]))
    return labels[ra, ca] != 0 and labels[ra, ca] == labels[rb, cb]


class PairMotions:
    """The pair's motions between vertices v = (x_h, y_h, psi, l): validity and expansion into
    samples. A vertex with l >= l0 is taut (the robot at l0); `dubins` is the OMPL Dubins space
    of the taut person's motion."""

    def __init__(
        self, fp: Footprint, params: ModelParams, config: GlobalPlannerConfig, dubins
    ) -> None:
        self.fp = fp
        self.l0 = params.leash_length
        self.min_leash = params.min_leash
        self.taut_only = config.taut_only
        self.dubins = dubins
        # Any point of the taut pair moves at most this much per unit of person path.
        self.sweep = 1.0 + math.tan(config.max_pull_angle)
        self._d0, self._d1 = dubins.allocState(), dubins.allocState()
        self._tmp = dubins.allocState()

    def robot(self, v) -> tuple[float, float]:
        ell = min(v[3], self.l0)
        return v[0] + ell * math.cos(v[2]), v[1] + ell * math.sin(v[2])

    def is_taut(self, v) -> bool:
        return v[3] >= self.l0 - 1e-9

    # --- validity ---------------------------------------------------------------------
    def pose_slack(self, px: float, py: float, psi: float, ell: float) -> float:
        ell = min(ell, self.l0)
        return self.fp.pair_slack(px, py, px + ell * math.cos(psi), py + ell * math.sin(psi))

    def state_valid(self, s) -> bool:
        return self.pose_slack(s[0], s[1], s[2], s[3]) >= 0.0

    def edge_kind(self, a, b) -> int:
        """_DUBINS when both ends are taut and the taut Dubins edge is clear, else
        _REPOSITION_PULL when that is clear (and slack is allowed), else 0."""
        if self.is_taut(a) and self.is_taut(b) and self.dubins_clear(a, b):
            return _DUBINS
        if self.taut_only:
            return 0
        return 0 if self.reposition_pull(a, b) is None else _REPOSITION_PULL

    def _dubins_states(self, a, b) -> float:
        for state, v in ((self._d0, a), (self._d1, b)):
            state.setX(v[0])
            state.setY(v[1])
            state.setYaw(v[2])
        return self.dubins.distance(self._d0, self._d1)

    def dubins_clear(self, a, b) -> bool:
        length = self._dubins_states(a, b)
        if length < 1e-9:
            return self.pose_slack(a[0], a[1], a[2], self.l0) >= 0.0
        tmp, fp = self._tmp, self.fp
        t = 0.0
        while True:
            self.dubins.interpolate(self._d0, self._d1, t / length, tmp)
            slack = self.pose_slack(tmp.getX(), tmp.getY(), tmp.getYaw(), self.l0)
            if slack < 0.0:
                return False
            if t >= length:
                return True
            t = min(t + max(slack + 0.5 * fp.step, fp.step) / self.sweep, length)

    def robot_move_clear(self, px: float, py: float, r0, r1) -> bool:
        """The robot walks straight r0 -> r1 while the person stands at (px, py): the robot's
        path, the leash swept over it, and l >= min_leash (l <= l0 holds: the disk is convex)."""
        fp = self.fp
        dx, dy = r1[0] - r0[0], r1[1] - r0[1]
        length = math.hypot(dx, dy)
        if length < 1e-9:
            return True
        # Closest approach of the robot to the person along the move.
        t_star = min(max(((px - r0[0]) * dx + (py - r0[1]) * dy) / (length * length), 0.0), 1.0)
        if math.hypot(r0[0] + t_star * dx - px, r0[1] + t_star * dy - py) < self.min_leash:
            return False
        if fp.segment_slack(r0[0], r0[1], r1[0], r1[1], fp.robot_threshold) < 0.0:
            return False
        t = 0.0
        while True:
            slack = fp.leash_slack(px, py, r0[0] + t * dx / length, r0[1] + t * dy / length)
            if slack < 0.0:
                return False
            if t >= length:
                return True
            t = min(t + max(slack + 0.5 * fp.step, fp.step), length)

    def pull_clear(self, a, b, d: float) -> bool:
        """Straight taut pull of the person a -> b, the robot l0 ahead along d: the person's
        path, the robot's path, and the leash (all on one line)."""
        fp, l0 = self.fp, self.l0
        ex, ey = l0 * math.cos(d), l0 * math.sin(d)
        return (
            fp.segment_slack(a[0], a[1], b[0], b[1], fp.person_threshold) >= 0.0
            and fp.segment_slack(a[0] + ex, a[1] + ey, b[0] + ex, b[1] + ey, fp.robot_threshold)
            >= 0.0
            and fp.segment_slack(a[0], a[1], b[0] + ex, b[1] + ey, fp.leash_threshold) >= 0.0
        )

    def reposition(self, px: float, py: float, r0, r1) -> list | None:
        """The slack robot's corners from r0 to r1 around the person standing at (px, py):
        straight when that is clear, else tucked in: via the point TUCK beyond min_leash from
        the person on the bisector (a guide dog stepping back to its handler to come round
        a jamb); None when neither is clear."""
        if self.robot_move_clear(px, py, r0, r1):
            return [r0, r1]
        a0 = math.atan2(r0[1] - py, r0[0] - px)
        mid = a0 + 0.5 * wrap(math.atan2(r1[1] - py, r1[0] - px) - a0)
        ell = self.min_leash + TUCK
        m = (px + ell * math.cos(mid), py + ell * math.sin(mid))
        if self.robot_move_clear(px, py, r0, m) and self.robot_move_clear(px, py, m, r1):
            return [r0, m, r1]
        return None

    def reposition_pull(self, a, b) -> list | None:
        """The motion a -> b as [(person position at its start, robot corners, mode), ...]: a
        slack robot move to the pull start, a straight taut pull, a slack move to b; None when
        blocked."""
        ra, rb = self.robot(a), self.robot(b)
        if math.hypot(b[0] - a[0], b[1] - a[1]) < 1e-9:
            corners = self.reposition(a[0], a[1], ra, rb)
            return None if corners is None else [((a[0], a[1]), corners, SLACK)]
        d = math.atan2(b[1] - a[1], b[0] - a[0])
        ex, ey = self.l0 * math.cos(d), self.l0 * math.sin(d)
        ta, tb = (a[0] + ex, a[1] + ey), (b[0] + ex, b[1] + ey)
        # Cheapest tests first: most candidate edges fail, usually at the pull.
        if self.fp.robot_slack(*ta) < 0.0 or self.fp.robot_slack(*tb) < 0.0:
            return None
        if not self.pull_clear(a, b, d):
            return None
        first = self.reposition(a[0], a[1], ra, ta)
        last = None if first is None else self.reposition(b[0], b[1], tb, rb)
        if last is None:
            return None
        return [
            ((a[0], a[1]), first, SLACK),
            ((a[0], a[1]), [ta, tb], TAUT),
            ((b[0], b[1]), last, SLACK),
        ]

    # --- expansion into samples --------------------------------------------------------
    # A sample is (robot x, robot y, person x, person y, mode of the motion leaving it).
    def expand(self, a, b, kind: int, spacing: float) -> list[tuple]:
        if kind == _DUBINS:
            return self.expand_dubins(a, b, spacing)
        out = []
        for person, corners, mode in self.reposition_pull(a, b) or []:
            if mode == TAUT:  # the person follows the robot's straight pull l0 behind it
                (r0x, r0y), (r1x, r1y) = corners
                n = max(1, math.ceil(math.hypot(r1x - r0x, r1y - r0y) / spacing))
                for i in range(n):
                    dx, dy = i / n * (r1x - r0x), i / n * (r1y - r0y)
                    out.append((r0x + dx, r0y + dy, person[0] + dx, person[1] + dy, TAUT))
                continue
            for r0, r1 in itertools.pairwise(corners):
                out += self.expand_robot_move(person[0], person[1], r0, r1, spacing)
        return out

    def expand_dubins(self, a, b, spacing: float) -> list[tuple]:
        length = self._dubins_states(a, b)
        n = max(1, math.ceil(length * self.sweep / spacing))
        out = []
        for i in range(n):
            self.dubins.interpolate(self._d0, self._d1, i / n, self._tmp)
            px, py, psi = self._tmp.getX(), self._tmp.getY(), self._tmp.getYaw()
            out.append((px + self.l0 * math.cos(psi), py + self.l0 * math.sin(psi), px, py, TAUT))
        return out

    def expand_robot_move(self, px, py, r0, r1, spacing: float) -> list[tuple]:
        n = math.ceil(math.hypot(r1[0] - r0[0], r1[1] - r0[1]) / spacing)
        return [
            (r0[0] + i / n * (r1[0] - r0[0]), r0[1] + i / n * (r1[1] - r0[1]), px, py, SLACK)
            for i in range(n)
        ]


class _MotionValidator(ob.MotionValidator):
    def __init__(self, si, motions: PairMotions) -> None:
        super().__init__(si)
        self._motions = motions

    def checkMotion(self, s1, s2, *last_valid) -> bool:
        a = (s1[0], s1[1], s1[2], s1[3])
        b = (s2[0], s2[1], s2[2], s2[3])
        return self._motions.edge_kind(a, b) != 0


def to_waypoints(samples: list[tuple]) -> tuple[np.ndarray, np.ndarray, float]:
    """Samples -> (q rows, modes, robot path length). The robot faces its direction of travel
    when taut (phi = the pull angle) and along the leash when slack (phi = 0), holding its
    heading where it stands still."""
    s = np.asarray(samples, dtype=float)
    r, h, modes = s[:, 0:2], s[:, 2:4], s[:, 4].astype(np.int8)
    lvec = r - h
    ell = np.hypot(lvec[:, 0], lvec[:, 1])
    psi = np.arctan2(lvec[:, 1], lvec[:, 0])
    step = np.diff(r, axis=0)
    step_len = np.hypot(step[:, 0], step[:, 1])
    theta = psi.copy()
    travel = np.arctan2(step[:, 1], step[:, 0])
    moving = (modes[:-1] == TAUT) & (step_len > 1e-9)
    theta[:-1][moving] = travel[moving]
    if len(theta) > 1 and modes[-2] == TAUT and step_len[-1] > 1e-9:
        theta[-1] = travel[-1]
    phi = wrap_angle(theta - psi)
    q = np.column_stack([r[:, 0], r[:, 1], theta, phi, ell])
    return q, modes, float(step_len.sum())


def shortcut(vertices: list[tuple], motions: PairMotions, deadline: float) -> list[tuple]:
    """Greedy simplification: from each kept vertex jump to the farthest later vertex that an
    edge reaches. OMPL's own simplifier cuts edges at interpolated points, which is only sound
    for straight-line motions; this one checks every edge it makes."""
    out = [vertices[0]]
    i = 0
    while i < len(vertices) - 1:
        j = len(vertices) - 1
        while j > i + 1 and (
            time.perf_counter() > deadline or motions.edge_kind(vertices[i], vertices[j]) == 0
        ):
            j -= 1
        out.append(vertices[j])
        i = j
    return out


def plan_global(
    grid: OccupancyGrid,
    q_start: np.ndarray,
    goal_q: np.ndarray,
    params: ModelParams,
    config: GlobalPlannerConfig,
) -> GlobalPath:
    """A path for robot and person from q_start to goal_q (both q = (x, y, theta, phi, l)),
    or a failure status with its reason, within config.time_limit."""
    t0 = time.perf_counter()
    name = config.planner + (" (taut only)" if config.taut_only else "")
    fp = Footprint(grid, params, config.margin, config.leash_clearance)
    q_start = np.asarray(q_start, dtype=float).reshape(-1)
    goal_q = np.asarray(goal_q, dtype=float).reshape(-1)
    note = ""
    if problem := endpoint_problem(fp, q_start, "start"):
        # A pair that strayed into its margin (tracking error near a jamb) is planned out with
        # the margin it has left rather than left standing; the footprints must be clear.
        fp, note = relaxed_for_start(grid, params, config, q_start)
        if fp is None:
            return failed(STATUS_START_INVALID, problem, name, t0)
    if q_start[4] > params.leash_length + 1e-6 or q_start[4] < params.min_leash - 1e-6:
        return failed(STATUS_START_INVALID, f"start leash length {q_start[4]:.2f} m", name, t0)
    if config.taut_only and q_start[4] < params.leash_length - 1e-6:
        return failed(STATUS_START_INVALID, "taut-only planning from a slack start", name, t0)
    if problem := endpoint_problem(fp, goal_q, "goal"):
        return failed(STATUS_GOAL_IN_COLLISION, problem, name, t0)
    if abs(goal_q[4] - params.leash_length) > 1e-6:
        return failed(STATUS_GOAL_IN_COLLISION, "goal must be taut (l = l0)", name, t0)
    ps, pg = person_pose(q_start), person_pose(goal_q)
    field = grid.blocked_distance
    if not same_component(field, fp.person_threshold, grid, ps, pg):
        reason = "no passage wide enough for the person between start and goal"
        return failed(STATUS_UNREACHABLE, reason, name, t0)
    if not same_component(field, fp.robot_threshold, grid, q_start[:2], goal_q[:2]):
        reason = "no passage wide enough for the robot between start and goal"
        return failed(STATUS_UNREACHABLE, reason, name, t0)

    # Vertices (x_h, y_h, psi, l) in a plain vector space (symmetric distance, straight
    # interpolation), so that both of RRT-Connect's trees grow; edges are PairMotions'.
    l0 = params.leash_length
    l_low = l0 if config.taut_only else params.min_leash
    l_high = l0 + (l0 - params.min_leash) * TAUT_SHARE / (1.0 - TAUT_SHARE)
    space = ob.RealVectorStateSpace(4)
    bounds = ob.RealVectorBounds(4)
    x_min, x_max, y_min, y_max = grid.extent
    for k, (lo, hi) in enumerate(((x_min, x_max), (y_min, y_max), (-math.pi, math.pi))):
        bounds.setLow(k, lo)
        bounds.setHigh(k, hi)
    bounds.setLow(3, l_low)
    bounds.setHigh(3, l_high)
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)
    dubins = ob.DubinsStateSpace(l0 / math.tan(config.max_pull_angle))
    motions = PairMotions(fp, params, config, dubins)
    ss.setStateValidityChecker(motions.state_valid)
    si = ss.getSpaceInformation()
    validator = _MotionValidator(si, motions)
    si.setMotionValidator(validator)

    start, goal = space.allocState(), space.allocState()
    for state, pose, ell in ((start, ps, q_start[4]), (goal, pg, l0)):
        state[0], state[1], state[2], state[3] = pose[0], pose[1], wrap(pose[2]), ell
    ss.setStartAndGoalStates(start, goal)
    # Every planner stops at its first solution (the optimising ones would spend the whole
    # limit); the shortcut pass below shortens it.
    objective = ob.PathLengthOptimizationObjective(si)
    objective.setCostThreshold(ob.Cost(math.inf))
    ss.setOptimizationObjective(objective)
    ss.setPlanner(PLANNERS[config.planner](si))
    ss.setup()
    search_time = config.time_limit - config.simplify_time - (time.perf_counter() - t0)
    if search_time <= 0.0:
        return failed(STATUS_UNREACHABLE, "time limit spent before the search", name, t0)
    ss.solve(search_time)
    if not ss.haveExactSolutionPath():
        reason = f"no path found within {config.time_limit:.2f} s"
        return failed(STATUS_UNREACHABLE, reason, name, t0)
    vertices = [(s[0], s[1], s[2], s[3]) for s in ss.getSolutionPath().getStates()]
    vertices = shortcut(vertices, motions, t0 + config.time_limit)
    samples = []
    for a, b in itertools.pairwise(vertices):
        kind = motions.edge_kind(a, b)
        if kind == 0:  # OMPL handed back an edge our validator rejects: never pass it on
            return failed(STATUS_UNREACHABLE, "planner returned an invalid edge", name, t0)
        samples += motions.expand(a, b, kind, config.waypoint_spacing)
    samples.append((goal_q[0], goal_q[1], pg[0], pg[1], TAUT))
    waypoints, modes, length = to_waypoints(samples)
    waypoints[0], waypoints[-1] = q_start, goal_q
    modes[-1] = modes[-2] if len(modes) > 1 else TAUT
    plan_ms = (time.perf_counter() - t0) * 1e3
    return GlobalPath(STATUS_OK, note, name, waypoints, modes, length, plan_ms)

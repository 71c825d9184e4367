"""The global planner for the robot-leash-person pair (architecture §4, issue 10): a person goal
in, a path of 5-D waypoints for the local MPC out, time-parameterised, with its cost, or a
failing status whose reason names the problem.

Order of work, cheapest first, so that an impossible goal is reported at once:
1. the start (robot, person and leash clear; else START_INVALID, or a start inside the margin
   planned out with the margin it has left), the goal on the map (else GOAL_OFF_MAP);
2. the final configuration of the pair (`planning.goal_config`: any heading when none is
   given, the nearest feasible one with the person inside the tolerance when the given one is
   not; GOAL_IN_COLLISION when the person has no place there);
3. the person's 2-D walking distance to it over the inflated map (`planning.person_reach`): no
   wave reaching the start means NO_PASSAGE wide enough for the person;
4. the search: `lattice` (`planning.lattice_planner`, the default) or an OMPL planner
   (`planning.ompl_planner`); UNREACHABLE when it finds nothing, `exhausted` (final for this
   start and goal) when the lattice expanded every state it can reach, not when a budget ran
   out.

Cost (what `lattice` minimises, and what every planner's path is scored by here, so that they
compare on equal terms): the pair's time to goal = the person's path at `comfortable_speed`
while taut + the robot's path at `reposition_speed` while slack + `switch_penalty_s` per
taut/slack switch, on the exact edges. `times` gives that clock at every waypoint.

Measured (bench/global_planning.py on the 20-scenario suite, 2 shared cores at
load ~25, so the times are inflated several-fold): the lattice solved 19/20 with a cost at the
median 1.00x (max 1.10x) of the best of two 10 s optimizing runs (the lattice at weight 1 on a
finer lattice, OMPL BIT*), deterministically; OMPL RRT-Connect 17/20 (some queries only some
seeds) at median 1.22x (max 2.58x) and a path that changes with the seed; the paper's A* 6/20
(taut only). Weight 1.3: on the suite 2.1x fewer expansions than weight 1 for +1.4 % mean cost;
1.6 saved 16 % more expansions for up to +19 % (s_bend). 32 headings instead of 48: 29 % fewer
expansions, worst cost 1.113x of the best vs 1.103x; 64: more expansions and 1.147x (an early
sweep, before the 2-D wave had knight moves).
The default: it solves the 90-degree junction and the straight doors that RRT-Connect's first
solutions detour or lose the person at. Taut turns keep room for a person trailing beyond l0
under the pull (`planning.pair_motions.person_stretch`): without it the planned side-door arc of
paper_doorway left a trailing person 0.20 m from the jamb (bench: a tractrix at l0 + 0.19 m
along the plan), with it 0.27 m. In closed loop the local MPC does not always execute the
planned slack repositioning there (README, open issues).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from ompl import base as ob

from domain.model import SLACK, TAUT, ModelParams, Q, person_position
from domain.occupancy_map import OccupancyGrid
from domain.se2 import wrap_angle
from lcmtypes.global_path_lcmt import global_path_lcmt
from planning.footprint import Footprint
from planning.goal_config import FinalConfig, resolve_goal
from planning.lattice_planner import LatticeSearch, SearchResult
from planning.ompl_planner import LOCKSTEP_TIME_LIMIT, ompl_search
from planning.pair_motions import PairMotions, person_stretch, turn_radius
from planning.person_reach import PersonReach

STATUS_OK = global_path_lcmt.OK
STATUS_GOAL_IN_COLLISION = global_path_lcmt.GOAL_IN_COLLISION
STATUS_UNREACHABLE = global_path_lcmt.UNREACHABLE
STATUS_START_INVALID = global_path_lcmt.START_INVALID
STATUS_GOAL_OFF_MAP = global_path_lcmt.GOAL_OFF_MAP
STATUS_NO_PASSAGE = global_path_lcmt.NO_PASSAGE

#: Statuses that are final for a goal and a map whatever the search (`GlobalPath.definite`).
DEFINITE_FAILURES = (STATUS_GOAL_IN_COLLISION, STATUS_GOAL_OFF_MAP, STATUS_NO_PASSAGE)

OMPL_PLANNERS = ("rrtconnect", "bitstar", "rrtstar")
PLANNER_NAMES = ("lattice", *OMPL_PLANNERS)


@dataclass(frozen=True)
class PersonGoal:
    """The person's destination."""

    x: float  # [m]
    y: float  # [m]
    tolerance: float = 0.5  # [m]
    theta: float | None = None  # final heading of the pair; None = any heading [rad]


@dataclass(frozen=True)
class GlobalPlannerConfig:
    # One of PLANNER_NAMES: the lattice finds the cheapest routes, deterministically (module
    # docstring); the OMPL planners are kept as options and baselines.
    planner: str = "lattice"
    # Budgets. Lockstep: the expansion count only; real time: also the wall-clock limit.
    max_expansions: int = 20000  # lattice states expanded per plan [-]
    time_limit: float = 0.5  # real-time mode: the whole plan [s] (OMPL in lockstep: 5 s)
    simplify_time: float = 0.05  # OMPL: of which the path shortcutting may use [s]
    seed: int = 1  # OMPL's RNG seed, set before every plan [-]
    # The pair.
    margin: float = 0.05  # clearance d beyond the robot and person radii [m]
    leash_clearance: float = 0.05  # clearance of the leash line from walls [m]
    max_pull_angle: float = math.pi / 4  # taut: |angle robot velocity - leash| [rad]
    taut_only: bool = False  # a rigid guide: the leash never goes slack
    # The cost: the pair's time to goal.
    comfortable_speed: float = 0.5  # the person's walking speed when guided [m/s]
    reposition_speed: float = 0.4  # the robot's speed round a standing person [m/s]
    switch_penalty_s: float = 1.0  # per taut/slack switch (stop, let go, take up) [s]
    # The lattice.
    heading_bins: int = 48  # leash directions [-] (7.5 deg)
    cell_size: float = 0.2  # states closer than this merge [m]
    primitive_length: float = 0.5  # the person's path per taut primitive [m]
    heuristic_weight: float = 1.3  # >1 trades the cost bound for speed [-]
    shot_range: float = 4.0  # Dubins shots to the goal from this close [m]
    # When the lattice is cut short by its budget or exhausted (beyond a pinch), a second
    # search also leaps this far along the person's shortest walk (Dubins, to the lattice
    # heading nearest the chord), longest first; () for no second search [m]
    leap_lengths: tuple[float, ...] = (3.0, 1.5)
    reach_resolution: float = 0.1  # cell of the person's 2-D Dijkstra [m]
    # A lattice exhausted within `pinch_states` states is a pinch: the pair stands where few
    # motions are clear (mid-mission, in a door at an angle: 3-7 states). The robot may first
    # walk toward the standing person by one of `back_off_m` (slack) and plan from there; only
    # when none helps is the exhaustion the planner's answer [-, m]
    pinch_states: int = 200
    back_off_m: tuple[float, ...] = (0.3, 0.45, 0.15)
    # The output.
    waypoint_spacing: float = 0.25  # robot path distance between waypoints [m]

    def __post_init__(self) -> None:
        if self.planner not in PLANNER_NAMES:
            names = sorted(PLANNER_NAMES)
            raise ValueError(f"planner must be one of {names}, got {self.planner!r}")
        if self.time_limit <= 0.0 or not 0.0 <= self.simplify_time < self.time_limit:
            raise ValueError("need time_limit > 0 and 0 <= simplify_time < time_limit")
        if not 0.0 < self.max_pull_angle < math.pi / 2:
            raise ValueError("max_pull_angle must be in (0, pi/2)")
        if self.margin < 0.0 or self.leash_clearance < 0.0 or self.waypoint_spacing <= 0.0:
            raise ValueError("margin, leash_clearance >= 0 and waypoint_spacing > 0 required")
        positive = ("comfortable_speed", "reposition_speed", "cell_size", "primitive_length")
        if any(getattr(self, name) <= 0.0 for name in positive) or self.switch_penalty_s < 0:
            raise ValueError(f"{', '.join(positive)} must be > 0, switch_penalty_s >= 0")
        if self.heading_bins < 8 or self.max_expansions < 1 or self.heuristic_weight < 1.0:
            raise ValueError("need heading_bins >= 8, max_expansions >= 1, heuristic_weight >= 1")
        if self.reach_resolution <= 0.0 or self.shot_range < 0.0:
            raise ValueError("reach_resolution must be > 0 and shot_range >= 0")
        if any(length <= 0.0 for length in self.leap_lengths):
            raise ValueError("leap_lengths must be > 0")


@dataclass(frozen=True)
class GlobalPath:
    status: int  # global_path_lcmt status const (STATUS_*)
    reason: str  # why it failed, naming the problem; "" on success
    planner: str
    waypoints: np.ndarray  # (N, 5) rows q = (x, y, theta, phi, l), start to goal
    modes: np.ndarray  # (N,) planned leash mode from each waypoint on, 0 slack / 1 taut
    length: float  # robot path length [m]
    plan_time_ms: float
    times: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (N,) [s from start]
    time_estimate_s: float = math.nan  # the plan's own estimate of the time to goal [s]
    cost: float = math.inf  # the cost minimised: the time to goal [s]
    note: str = ""  # what was relaxed to plan; "" when nothing was
    exhausted: bool = False  # UNREACHABLE: the lattice search was exhausted, not cut short
    # UNREACHABLE, cut short by its budget: the lattice search, to resume (`plan_global`).
    search: LatticeSearch | None = field(default=None, repr=False, compare=False)

    @property
    def ok(self) -> bool:
        return self.status == STATUS_OK

    @property
    def definite(self) -> bool:
        """A failure that is final for this start, goal and map (retrying cannot help): no
        place at the goal, a goal off the map, no passage for the person, or a lattice search
        exhausted without reaching the goal (a search cut short by its budget may pass)."""
        return self.status in DEFINITE_FAILURES or (
            self.status == STATUS_UNREACHABLE and self.exhausted
        )


def along_leash(q: np.ndarray, d: float) -> np.ndarray:
    """q with the robot moved d toward the standing person on the leash's line (away if d < 0)."""
    psi = float(q[2] - q[3])
    out = q.copy()
    out[0], out[1], out[4] = q[0] - d * math.cos(psi), q[1] - d * math.sin(psi), q[4] - d
    return out


def with_slack_prefix(
    q: np.ndarray, q_from: np.ndarray, path: GlobalPath, cfg: GlobalPlannerConfig, why: str
) -> GlobalPath:
    """`path` (from q_from) preceded by the robot's straight slack walk from q to q_from."""
    d = math.dist(q[:2], q_from[:2])
    n = max(1, math.ceil(d / cfg.waypoint_spacing - 1e-9))
    walk = q + np.linspace(0.0, 1.0, n + 1)[:-1, None] * (q_from - q)
    waypoints = np.vstack([walk, path.waypoints])
    modes = np.concatenate([np.full(n, SLACK), path.modes]).astype(np.int8)
    times = path_times(waypoints, modes, cfg)
    return replace(
        path,
        waypoints=waypoints,
        modes=modes,
        length=path.length + d,
        times=times,
        time_estimate_s=float(times[-1]),
        cost=float(times[-1]),
        note="; ".join(n for n in (why, path.note) if n),
    )


def backed_off(
    grid: OccupancyGrid,
    q: np.ndarray,
    goal: PersonGoal,
    params: ModelParams,
    cfg: GlobalPlannerConfig,
    fp: Footprint,
    pinched: SearchResult,
    **kw: Any,
) -> GlobalPath | None:
    """Out of a pinch: the robot walks straight toward the standing person (slack; the
    person and the leash's line stay where they are) by the first of `cfg.back_off_m` that is
    clear and leaves a route, and that route follows. None when no back-off helps."""
    for d in cfg.back_off_m:
        if q[4] - d < params.min_leash:
            continue
        qb = along_leash(q, d)
        if fp.segment_slack(q[0], q[1], qb[0], qb[1], fp.robot_threshold) < 0.0:
            continue
        path = plan_global(grid, qb, goal, params, cfg, back_off=False, **kw)
        if path.ok:
            why = (
                f"backed {d:.2f} m toward the person out of a pinch (the lattice from the "
                f"pair's state: exhausted after {pinched.expansions} states)"
            )
            return with_slack_prefix(q, qb, path, cfg, why)
    return None


def robot_goal(person_goal_x: float, person_goal_y: float, theta: float, params: ModelParams):
    """The robot's goal q for a person goal and heading: l0 ahead of the person, phi 0, taut."""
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


def failed(
    status: int,
    reason: str,
    planner: str,
    t0: float,
    note: str = "",
    exhausted: bool = False,
    search: LatticeSearch | None = None,
) -> GlobalPath:
    return GlobalPath(
        status,
        reason,
        planner,
        np.zeros((0, 5)),
        np.zeros(0, dtype=np.int8),
        0.0,
        (time.perf_counter() - t0) * 1e3,
        note=note,
        exhausted=exhausted,
        search=search,
    )


def person_pose(q: np.ndarray) -> tuple[float, float, float]:
    """(x_h, y_h, psi) of a configuration q = (x, y, theta, phi, l)."""
    xh, yh = person_position(Q(*q))
    return float(xh), float(yh), float(q[2] - q[3])


def endpoint_problem(fp: Footprint, q: np.ndarray, what: str, *, leash: bool = True) -> str:
    """Why the configuration q is not valid (its leash's line too, when `leash`), or '' when
    it is."""
    if q.shape != (5,) or not np.all(np.isfinite(q)):
        return f"{what} is not a finite 5-vector"
    px, py, _ = person_pose(q)
    problems = []
    if fp.robot_slack(q[0], q[1]) < 0.0:
        problems.append(f"robot clearance {fp.distance(q[0], q[1]):.2f} m")
    if fp.person_slack(px, py) < 0.0:
        problems.append(f"person clearance {fp.person_distance(px, py):.2f} m")
    if leash and not problems and fp.leash_slack(px, py, q[0], q[1]) < 0.0:
        problems.append("leash crosses an obstacle")
    if not problems:
        return ""
    need = f"(need {fp.robot_threshold:.2f} / {fp.person_threshold:.2f} m)"
    return f"{what} in collision: {', '.join(problems)} {need}"


def taut_start(q: np.ndarray, params: ModelParams) -> np.ndarray:
    """q with a leash stretched beyond l0 by at most `max_stretch` (leash and arm give under the
    pull; the hybrid state reports the measured l when taut) taken in to l0, the pair the
    planner's motions start from. Refusing it failed every replan of a pulling pair, and the
    pair stood while the planner retried (paper_doorway seed 5: 3 s at l = 1.22-1.33 m)."""
    l0 = params.leash_length
    if q.shape == (5,) and l0 < q[4] <= l0 + params.max_stretch + 1e-6:
        q = q.copy()
        q[4] = l0
    return q


def relaxed_for_start(
    grid: OccupancyGrid,
    params: ModelParams,
    config: GlobalPlannerConfig,
    q: np.ndarray,
    avoid: Sequence[tuple[float, float, float]],
    fp: Footprint,
) -> tuple[Footprint | None, str]:
    """A Footprint with the margin the start q still has, and a note saying so; None when a
    footprint overlaps a wall at q's cells (the field there below the bare radius) or the leash
    collides. The margin left may be negative, down to minus the look-up pad: a pair whose
    footprints are clear by less than the pad (a person pulled close to a jamb) is still
    planned out, as the local MPC's start check accepts it; refusing it left the pair standing
    for the rest of the mission (paper_doorway seed 4: field 0.225 m for a 0.2 m person). The
    leash's clearance is relaxed the same way (long_corridor s1: a leash 0.011 m inside its pad
    beside a jamb failed every replan for 148 s). A slack leash whose line is blocked even
    so (round a corner, robot and person each side of a jamb) is planned from too: the walks
    out of such a start straighten it (`PairMotions.reposition`, draped); refusing it left
    the pair standing 80 s to the timeout (s_bend, the `offset` person). `fp`: the planner's
    own Footprint for `config`, whose leash slack is the one asked for."""
    if q.shape != (5,) or not np.all(np.isfinite(q)):
        return None, ""
    floor = -fp.pad
    px, py, _ = person_pose(q)
    leash_left = fp.leash_slack(px, py, q[0], q[1])
    leash = max(config.leash_clearance + max(floor, min(0.0, leash_left - 1e-6)), 0.0)
    bare = Footprint(grid, params, floor, leash, avoid)
    slack = q[4] < params.leash_length - 1e-6
    if endpoint_problem(bare, q, "start", leash=not slack):
        return None, ""
    left = min(bare.robot_slack(q[0], q[1]), bare.person_slack(px, py))
    # Never stricter than the margin asked for (a start refused for its leash alone).
    margin = min(config.margin, floor + max(0.0, left - 1e-6))
    relaxed = [f"d = {margin:.3f} m"] if margin < config.margin else []
    if leash < config.leash_clearance:
        relaxed.append(f"leash clearance {leash:.3f} m")
    note = f"start inside the clearance margin: planned with {', '.join(relaxed)}"
    if bare.leash_slack(px, py, q[0], q[1]) < 0.0:
        note += "; the slack leash round a corner, straightened by the first walk"
    return Footprint(grid, params, margin, leash, avoid), note


def to_waypoints(samples: list[tuple]) -> tuple[np.ndarray, np.ndarray, float]:
    """Samples (robot x, robot y, person x, person y, mode) -> (q rows, modes, robot path
    length). The robot faces its direction of travel when taut (phi = the pull angle) and along
    the leash when slack (phi = 0), holding its heading where it stands still."""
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


def path_times(waypoints: np.ndarray, modes: np.ndarray, cfg: GlobalPlannerConfig) -> np.ndarray:
    """The pair's clock at each waypoint [s]: a taut step takes the person's path at
    comfortable_speed, a slack one the robot's at reposition_speed, and each switch of mode
    switch_penalty_s; the path's cost is the last entry."""
    if len(waypoints) == 0:
        return np.zeros(0)
    robot = waypoints[:, :2]
    person = np.column_stack(person_position(Q(*waypoints.T)))
    robot_step = np.hypot(*np.diff(robot, axis=0).T)
    person_step = np.hypot(*np.diff(person, axis=0).T)
    mode = modes[:-1]
    dt = np.where(
        mode == TAUT, person_step / cfg.comfortable_speed, robot_step / cfg.reposition_speed
    )
    switch = np.concatenate([[False], mode[1:] != mode[:-1]])
    dt = dt + switch * cfg.switch_penalty_s
    return np.concatenate([[0.0], np.cumsum(dt)])


def plan_global(
    grid: OccupancyGrid,
    q_start: np.ndarray,
    goal: PersonGoal,
    params: ModelParams,
    cfg: GlobalPlannerConfig,
    *,
    avoid: Sequence[tuple[float, float, float]] = (),
    realtime: bool = False,
    leash_stiffness: float = math.inf,
    resume: LatticeSearch | None = None,
    back_off: bool = True,
) -> GlobalPath:
    """A path for robot and person from q_start = (x, y, theta, phi, l) to the person goal, or a
    failure status with its reason. `avoid`: discs (x, y, radius) the person's centre must not
    enter. Lockstep (`realtime` False): only expansion budgets bound the lattice search, so the
    same inputs give the same path; real time: cfg.time_limit bounds it too.
    `leash_stiffness`: the identified leash-and-arm stiffness [N/m]; taut turns keep room for
    the person trailing beyond l0 under the pull (`planning.pair_motions.person_stretch`).
    `resume`: the `search` of an earlier failed plan to the same goal on the same map, from a
    start the caller knows has not moved: the lattice search goes on from where its budget
    stopped it (another cfg.max_expansions, and in real time cfg.time_limit) instead of
    repeating the same expansions. `back_off`: out of a pinch, try backing the robot toward
    the person first (`backed_off`)."""
    t0 = time.perf_counter()
    name = cfg.planner + (" (taut only)" if cfg.taut_only else "")
    avoid = tuple((float(x), float(y), float(r)) for x, y, r in avoid)
    fp = Footprint(grid, params, cfg.margin, cfg.leash_clearance, avoid)
    # What a plan from another start (slack taken up, backed off) is planned with too.
    kw = {"avoid": avoid, "realtime": realtime, "leash_stiffness": leash_stiffness}
    q_start = taut_start(np.asarray(q_start, dtype=float).reshape(-1), params)
    note = ""
    if problem := endpoint_problem(fp, q_start, "start"):
        # A pair that strayed into its margin (tracking error near a jamb) is planned out with
        # the margin it has left rather than left standing; the footprints must be clear.
        relaxed, note = relaxed_for_start(grid, params, cfg, q_start, avoid, fp)
        if relaxed is None:
            return failed(STATUS_START_INVALID, problem, name, t0)
        fp = relaxed
    # Nearer than min_leash is a start like any slack one (tracking error at the end of a walk
    # round the person, or a person who stepped up): its walks out keep from coming nearer
    # still (`PairMotions.robot_move_clear`).
    if not 0.0 < q_start[4] <= params.leash_length + 1e-6:
        return failed(STATUS_START_INVALID, f"start leash length {q_start[4]:.2f} m", name, t0)
    if cfg.taut_only and q_start[4] < params.leash_length - 1e-6:
        # A rigid guide first takes up the slack: the robot walks away from the standing
        # person to l0 (refused outright, the taut-only baseline never left its start).
        gap = params.leash_length - float(q_start[4])
        q_taut = along_leash(q_start, -gap)
        if fp.segment_slack(*q_start[:2], *q_taut[:2], fp.robot_threshold) < 0.0:
            why = f"taut-only planning from a slack start: no room to take up {gap:.2f} m"
            return failed(STATUS_START_INVALID, why, name, t0)
        path = plan_global(grid, q_taut, goal, params, cfg, back_off=back_off, **kw)
        if not path.ok:
            return path
        return with_slack_prefix(q_start, q_taut, path, cfg, f"took up {gap:.2f} m of slack")
    x_min, x_max, y_min, y_max = grid.extent
    if not (math.isfinite(goal.x) and math.isfinite(goal.y) and goal.tolerance > 0.0) or not (
        x_min <= goal.x < x_max and y_min <= goal.y < y_max
    ):
        reason = (
            f"goal ({goal.x:.2f}, {goal.y:.2f}) is off the map "
            f"[{x_min:.2f}, {x_max:.2f}] x [{y_min:.2f}, {y_max:.2f}] m"
        )
        return failed(STATUS_GOAL_OFF_MAP, reason, name, t0)
    px, py, psi = person_pose(q_start)
    arrival = math.atan2(goal.y - py, goal.x - px)
    final = resolve_goal(fp, params, goal.x, goal.y, goal.tolerance, goal.theta, arrival)
    if isinstance(final, str):
        return failed(STATUS_GOAL_IN_COLLISION, final, name, t0)
    reach = PersonReach(
        grid,
        fp.person_grid,
        fp.person_threshold,
        final.person,
        cfg.reach_resolution,
    )
    if reach.distance(px, py) == math.inf:
        reason = (
            f"no passage wide enough for the person ({2 * fp.person_threshold:.2f} m with "
            f"margins) from ({px:.2f}, {py:.2f}) to the goal ({goal.x:.2f}, {goal.y:.2f})"
        )
        return failed(STATUS_NO_PASSAGE, reason, name, t0)
    stretch = person_stretch(params, cfg.comfortable_speed, leash_stiffness)
    motions = PairMotions(
        fp, params, cfg.max_pull_angle, cfg.taut_only, dubins_space(params, cfg), stretch
    )
    search = None
    if cfg.planner == "lattice":
        deadline = t0 + cfg.time_limit if realtime else None
        search = (
            resume
            if resume is not None
            else LatticeSearch(
                motions, params, cfg, reach, final, goal.tolerance, q_start, (px, py)
            )
        )
        result = search.run(deadline)
        failed_far = not result.exhausted or result.expansions > cfg.pinch_states
        if result.samples is None and failed_far and resume is None and cfg.leap_lengths:
            # Cut short or exhausted (not pinched): once more from the start, leaping along the
            # person's walk where walls hem the lattice in; the search resumed from now on.
            search = LatticeSearch(
                motions, params, cfg, reach, final, goal.tolerance, q_start, (px, py), leaps=True
            )
            result = search.run(deadline)
    else:
        limit = cfg.time_limit if realtime else max(cfg.time_limit, LOCKSTEP_TIME_LIMIT)
        start = (px, py, psi, float(q_start[4]))
        result = _ompl(motions, params, cfg, final, start, grid, t0, limit)
    if result.samples is None:
        pinch = result.exhausted and result.expansions <= cfg.pinch_states
        # A rigid guide never lets the leash go, so never backs off.
        if (
            pinch
            and back_off
            and not cfg.taut_only
            and (out := backed_off(grid, q_start, goal, params, cfg, fp, result, **kw)) is not None
        ):
            return replace(out, plan_time_ms=(time.perf_counter() - t0) * 1e3)
        resumable = None if result.exhausted else search
        return failed(
            STATUS_UNREACHABLE, result.reason, name, t0, final.note, result.exhausted, resumable
        )
    waypoints, modes, length = to_waypoints(result.samples)
    waypoints[0] = q_start
    if result.final_q is not None:
        waypoints[-1] = result.final_q
    modes[-1] = modes[-2] if len(modes) > 1 else TAUT
    times = path_times(waypoints, modes, cfg)
    notes = "; ".join(n for n in (note, final.note, result.reason) if n)
    plan_ms = (time.perf_counter() - t0) * 1e3
    return GlobalPath(
        STATUS_OK,
        "",
        name,
        waypoints,
        modes,
        length,
        plan_ms,
        times,
        float(times[-1]),
        float(times[-1]),
        notes,
    )


def dubins_space(params: ModelParams, cfg: GlobalPlannerConfig) -> ob.DubinsStateSpace:
    """The taut person's Dubins curves (pure geometry: OMPL's RNG is not involved)."""
    return ob.DubinsStateSpace(turn_radius(params, cfg.max_pull_angle))


def _ompl(motions, params, cfg, final: FinalConfig, start, grid, t0, limit) -> SearchResult:
    """The OMPL search to a taut final configuration (the bearing from start to goal, or the
    nearest clear heading to it, when the goal leaves the heading free)."""
    if final.leash < params.leash_length - 1e-9:
        return SearchResult(None, None, "the OMPL planners need a taut final configuration", 0)
    gx, gy = final.person
    psi = final.psi
    if psi is None:
        psi = final.nearest_heading(math.atan2(gy - start[1], gx - start[0]))
    return ompl_search(motions, params, cfg, start, (gx, gy, psi), grid.extent, t0, limit)

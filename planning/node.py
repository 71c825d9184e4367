"""The planning process (architecture §2 and §4): hybrid state + goal + map in, the global path
and the 10 Hz local plan out.

Each `plan` tick takes the newest hybrid state and, in this order, publishes a safe stop plan
(SAFE_STOP, with the reason) when there is no valid, fresh, finite state, no map or no goal;
a goal-reached plan (GOAL_REACHED, zero inputs) when the person is within the goal's
tolerance; a stop with UNREACHABLE (and the global planner's reason) when the goal cannot be
reached at all (`GlobalPath.definite`: also a lattice search exhausted from the pair's state, a
proof on the planner's lattice that no route is left), or with NO_PATH while a global path is
missing for a reason that may pass (retried every GLOBAL_RETRY_S); and otherwise the local
MPC's plan (itself a safe stop when its solve failed or was late). The global path is
replanned when the goal or the map changes or the robot strays from the path, and
re-published at 1 Hz. The plan's utime is the hybrid state's; its knot times are relative to
it.

No stalls: while guiding, a `ProgressMonitor` watches the person's progress along the plan.
When it stops (less than 0.1 m in 10 s by default) the node recovers instead of going on
toggling: first it replans from the current state; if the pair stalls again, it marks the
place ahead of the person as blocked (an `avoid` disc) and plans another route (dropping the
marks again when no route avoids them). Each recovery is logged in the heartbeat's detail
and counted in metrics.json. A goal the planner had to relax (another heading) is said there
too, as `plan_note` (GlobalPath.note).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import replace

import numpy as np

from control.config import ControlConfig
from domain.model import TAUT, ModelParams, Q, person_position
from domain.occupancy_map import OccupancyGrid
from domain.scenario import Scenario
from lcmtypes.global_path_lcmt import global_path_lcmt
from lcmtypes.guide_goal_lcmt import guide_goal_lcmt
from lcmtypes.hybrid_state_lcmt import hybrid_state_lcmt
from lcmtypes.local_plan_lcmt import local_plan_lcmt
from lcmtypes.occupancy_grid_lcmt import occupancy_grid_lcmt
from perception.config import PerceptionConfig
from planning.config import PlanningConfig
from planning.global_planner import GlobalPath, PersonGoal, plan_global
from planning.lattice_planner import LatticeSearch
from planning.local_mpc import FastLocalPlanner, MpcBase
from planning.local_mpc_paper import PaperLocalPlanner
from planning.person_walk import WalkOffsetEstimator
from planning.progress import ProgressMonitor, Recovery
from planning.safe_plan import (
    STATUS_GOAL_REACHED,
    STATUS_NAMES,
    STATUS_NO_PATH,
    STATUS_OK,
    STATUS_SAFE_STOP,
    STATUS_UNREACHABLE,
    LocalPlanResult,
    safe_stop_plan,
    status_name,
)
from runtime.input_bounds import guide_goal_check, hybrid_state_check, map_check
from runtime.node import Node, NodeState

GLOBAL_RETRY_S = 1.0  # a global plan that failed for a reason that may pass is retried [s]
# A retry resumes the last search, cut short by its budget, while the pair has moved less than
# this since (robot position or leash length; leash direction): estimation noise, not motion.
RESUME_MOVE_M = 0.03
RESUME_TURN_RAD = math.radians(1.0)
MAX_RECOVERIES_SHOWN = 50  # the heartbeat lists at most this many (the count is exact)


def person_goal(msg: guide_goal_lcmt) -> PersonGoal:
    """The PersonGoal a `guide_goal_lcmt` asks for (has_theta false: any heading)."""
    theta = float(msg.theta) if msg.has_theta else None
    return PersonGoal(float(msg.x), float(msg.y), float(msg.tolerance), theta)


def local_plan_message(plan: LocalPlanResult, utime: int, plan_id: int) -> local_plan_lcmt:
    """`local_plan_lcmt` of a plan: one entry per knot, the last repeating the last input."""
    msg = local_plan_lcmt()
    msg.utime, msg.plan_id, msg.status = int(utime), int(plan_id), int(plan.status)
    msg.reason, msg.solver = plan.reason[:200], plan.solver
    msg.solve_time_ms, msg.iterations, msg.cost = plan.solve_time_ms, plan.iterations, plan.cost
    n = len(plan.times)
    msg.num_knots = n
    inputs = np.vstack([plan.inputs, plan.inputs[-1:]]) if len(plan.inputs) else np.zeros((n, 3))
    msg.t = plan.times.tolist()
    msg.x, msg.y, msg.theta, msg.phi, msg.l = (plan.states[:, i].tolist() for i in range(5))
    msg.mode = [int(m) for m in plan.modes]
    msg.force = plan.forces.tolist()
    msg.vx, msg.vy, msg.omega = (inputs[:, i].tolist() for i in range(3))
    msg.valid = True
    return msg


class PlanningNode(Node):
    main_task = "plan"

    def __init__(
        self,
        params: ModelParams,
        cfg: PlanningConfig,
        *,
        grid: OccupancyGrid | None = None,
        control: ControlConfig | None = None,
        leash_stiffness: float = math.inf,
    ):
        super().__init__("planning")
        self.params = params
        self.cfg = cfg
        # perception's identified leash-and-arm stiffness: the global plan keeps room at taut
        # turns for the person trailing beyond l0 under the pull [N/m]
        self.leash_stiffness = leash_stiffness
        planner_cls = FastLocalPlanner if cfg.formulation == "fast" else PaperLocalPlanner
        # control's acceleration limits bound the plan's input rates: what it checks is run
        self.planner: MpcBase = planner_cls(params, cfg.local, cfg.safe, control)
        self.grid = grid
        self._grid_key: tuple | None = None
        self.state_msg: hybrid_state_lcmt | None = None
        self.goal: PersonGoal | None = None
        self.goal_id = 0
        self.path: GlobalPath | None = None
        self._path_goal: tuple | None = None
        self._path_utime = 0
        self._path_msg: global_path_lcmt | None = None
        self.plan_note = ""  # what the planner relaxed to plan (GlobalPath.note), "" if nothing
        self.unreachable = ""  # why the current goal cannot be reached, "" while it may be
        self._routed: set[tuple] = set()  # goals a route was found to on the current map
        self.last_plan: LocalPlanResult | None = None
        self._last_plan_utime = 0
        self.plan_id = 0
        self.replans = 0
        self.counts = dict.fromkeys(STATUS_NAMES.values(), 0)
        self.solve_times: deque[float] = deque(maxlen=200)
        self.last_reason = ""
        self.progress = ProgressMonitor(cfg.progress)
        # The paper-faithful baseline keeps the paper's person, who walks along the leash.
        walk = (
            cfg.walk_offset
            if cfg.formulation == "fast"
            else replace(cfg.walk_offset, enabled=False)
        )
        self.walk = WalkOffsetEstimator(walk)
        self.avoid: list[tuple[float, float, float]] = []  # blocked places for this goal
        self.recoveries: list[Recovery] = []
        self._stalls_in_a_row = 0
        self._failing_since: int | None = None  # utime of the first of the failed plans in a row
        # Out-of-range states, goals and maps are dropped and counted at receipt
        # (runtime.input_bounds).
        state_check = hybrid_state_check(params)
        self.subscribe("hybrid_state", self.on_state, allow_nonfinite=True, check=state_check)
        self.subscribe("guide_goal", self.on_goal, check=guide_goal_check)
        self.subscribe("map", self.on_map, check=map_check(params))
        self.every(cfg.local_rate_hz, self.plan, name="plan")
        self.every(cfg.path_republish_hz, self.republish_path, name="path")

    @classmethod
    def from_scenario(cls, scenario: Scenario, *, seed: int) -> PlanningNode:
        del seed  # planning is deterministic (OMPL's RNG is seeded by the global planner)
        perception = scenario.section("perception", PerceptionConfig)
        return cls(
            scenario.model,
            scenario.section("planning", PlanningConfig),
            control=scenario.section("control", ControlConfig),
            leash_stiffness=perception.tracking.leash_stiffness,
        )

    # --- inputs --------------------------------------------------------------------------
    def on_state(self, msg: hybrid_state_lcmt) -> None:
        self.state_msg = msg
        q = Q(msg.x, msg.y, msg.theta, msg.phi, msg.l)
        if msg.valid and all(math.isfinite(v) for v in q):
            self.walk.update(msg.utime * 1e-6, q, int(msg.mode))

    def on_goal(self, msg: guide_goal_lcmt) -> None:
        self.goal = person_goal(msg) if msg.valid else None
        self.goal_id = msg.goal_id

    def on_map(self, msg: occupancy_grid_lcmt) -> None:
        if not msg.valid:
            return
        key = (
            msg.width,
            msg.height,
            msg.resolution,
            msg.origin_x,
            msg.origin_y,
            hash(bytes(np.asarray(msg.cells, dtype=np.int8))),
        )
        if key != self._grid_key:
            self.grid = OccupancyGrid.from_lcm(msg)
            self._grid_key = key
            self.path = None  # a new map invalidates the path, and may make the goal reachable
            self.unreachable = ""
            self._routed.clear()

    # --- the 10 Hz loop --------------------------------------------------------------------
    def plan(self) -> None:
        now = self.now_utime()
        st = self.state_msg
        utime = st.utime if st is not None else now
        q = None if st is None else np.array([st.x, st.y, st.theta, st.phi, st.l], dtype=float)
        mode = TAUT if st is None else int(st.mode)
        reason = self._precondition(now, st, q)
        if reason:
            self._publish(self._stop(q, mode, reason, now), utime)
            return
        assert q is not None and self.goal is not None and self.grid is not None
        if self._goal_reached(q):
            plan = safe_stop_plan(
                q,
                mode,
                np.zeros(3),
                self.params,
                self.cfg.safe,
                "goal reached",
                status=STATUS_GOAL_REACHED,
            )
            self._publish(plan, utime)
            return
        self._update_path(q, now)
        if self.unreachable:
            self._publish(
                self._stop(q, mode, self.unreachable, now, status=STATUS_UNREACHABLE), utime
            )
            return
        if self.path is not None and self.path.ok:
            self._watch_progress(q, utime * 1e-6, now)  # a recovery replans: it may fail
        if self.path is None or not self.path.ok:
            why = "no global path" if self.path is None else f"no global path: {self.path.reason}"
            self._publish(self._stop(q, mode, why, now, status=STATUS_NO_PATH), utime)
            return
        self.planner.params = replace(self.planner.params, walk_offset=self.walk.offset)
        plan = self.planner.solve(
            q,
            mode,
            self.path.waypoints,
            self.path.modes,
            self.grid,
            t_now=utime * 1e-6,
            times=self.path.times,
            u_now=self._input_now(utime),
            realtime=self.realtime,
        )
        self.solve_times.append(plan.solve_time_ms)
        # Plans missed for the clock (real time) say nothing of the route: not counted.
        if plan.status == STATUS_OK:
            self._failing_since = None
        elif self._failing_since is None and not plan.details.get("clock"):
            self._failing_since = now
        self._publish(plan, utime)

    def _precondition(self, now: int, st: hybrid_state_lcmt | None, q: np.ndarray | None) -> str:
        if st is None or q is None:
            return "no hybrid state"
        if not np.isfinite(q).all() or not math.isfinite(st.tension):
            return "non-finite hybrid state"
        if not st.valid:
            return "hybrid state invalid"
        age = (now - st.utime) * 1e-6
        if age > self.cfg.max_state_age_s:
            return f"stale hybrid state ({age:.2f} s old)"
        if self.grid is None:
            return "no map"
        if self.goal is None:
            return "no goal"
        return ""

    def _goal_reached(self, q: np.ndarray) -> bool:
        assert self.goal is not None
        xh, yh = person_position(Q(*q))
        reach = self.cfg.goal_tolerance_share * self.goal.tolerance
        return math.hypot(xh - self.goal.x, yh - self.goal.y) <= reach

    def _stop(
        self,
        q: np.ndarray | None,
        mode: int,
        reason: str,
        now: int,
        *,
        status: int = STATUS_SAFE_STOP,
    ) -> LocalPlanResult:
        """Decelerate from what the robot was last told to do."""
        self.planner.reset()  # the robot stops: the last solution must not warm-start
        self._failing_since = None  # the MPC's own failures in a row are counted afresh
        u_now = self._input_now(now)
        return safe_stop_plan(q, mode, u_now, self.params, self.cfg.safe, reason, status=status)

    def _input_now(self, utime: int) -> np.ndarray:
        """The input the last published plan holds at `utime` (zeros before any plan)."""
        if self.last_plan is None:
            return np.zeros(3)
        return self.last_plan.input_at((utime - self._last_plan_utime) * 1e-6)

    def _publish(self, plan: LocalPlanResult, utime: int) -> None:
        self.plan_id += 1
        name = status_name(plan.status)
        self.counts[name] = self.counts.get(name, 0) + 1
        if plan.status != STATUS_OK:
            self.last_reason = plan.reason
        self.last_plan, self._last_plan_utime = plan, utime
        self.publish("local_plan", local_plan_message(plan, utime, self.plan_id))

    # --- global path -----------------------------------------------------------------------
    def _update_path(self, q: np.ndarray, now: int) -> None:
        assert self.goal is not None and self.grid is not None
        goal_key = (self.goal_id, self.goal)
        if goal_key != self._path_goal:
            self.avoid.clear()  # blocked places belong to the goal they were found on
            self._stalls_in_a_row = 0
            self.unreachable = ""
        if self._needs_global_plan(q, goal_key, now):
            # A new plan for the same goal continues the progress window (a pair that strays
            # and replans again and again in one place is stalled too).
            self._plan_path(q, now, goal_key, keep_window=goal_key == self._path_goal)

    def _plan_path(self, q: np.ndarray, now: int, goal_key: tuple, *, keep_window: bool) -> None:
        """Plan from q; a plan around blocked places that fails is retried without them, and
        only a definite failure without them makes the goal unreachable."""
        assert self.goal is not None and self.grid is not None
        cfg = self.cfg.global_planner
        # a wall-clock limit on the search in real time only
        kw = {"realtime": self.realtime, "leash_stiffness": self.leash_stiffness}
        resume = self._resumable(q, goal_key)
        if resume is not None:  # the last search was cut short by its budget: go on with it
            path = plan_global(self.grid, q, self.goal, self.params, cfg, resume=resume, **kw)
        else:
            path = plan_global(self.grid, q, self.goal, self.params, cfg, avoid=self.avoid, **kw)
        if not path.ok and self.avoid:
            self._record("replan", f"no route avoids {len(self.avoid)} blocked place(s): "
                                   f"{path.reason}; planning without them", now)  # fmt: skip
            self.avoid.clear()
            path = plan_global(self.grid, q, self.goal, self.params, cfg, **kw)
        was_routed = self.path is not None and self.path.ok
        self.path, self.plan_note = path, path.note
        # An exhausted lattice proves the goal unreachable from where the pair stands; if a
        # route to it was found on this map before, the pair is pinched (tracking error in a
        # door), not the goal unreachable: it stands and retries.
        pinched = path.exhausted and goal_key in self._routed
        if pinched and was_routed:  # said once, not at every retry
            self._record("replan", f"no route from here ({path.reason}), but the goal had "
                                   "one: the pair is pinched; retrying", now)  # fmt: skip
        self.unreachable = (
            f"goal unreachable: {path.reason}" if path.definite and not pinched else ""
        )
        if path.ok:
            self._routed.add(goal_key)
        self._path_goal, self._path_utime = goal_key, now
        self.replans += 1
        self.planner.reset()
        self._failing_since = None
        if path.ok:
            self.progress.reset(self._person_path(path), keep_window=keep_window)
        self._path_msg = self._path_message(now)
        self.publish("global_path", self._path_msg)

    def _resumable(self, q: np.ndarray, goal_key: tuple) -> LatticeSearch | None:
        """The last plan's search when it was cut short by its budget, for the same goal and
        map, without avoided places, and the pair has not moved since (it stands while there
        is no path): that search's start is still the pair's. None otherwise."""
        last = self.path
        if last is None or last.search is None or goal_key != self._path_goal or self.avoid:
            return None
        d = q - last.search.q_start
        moved = max(math.hypot(d[0], d[1]), abs(d[4])) > RESUME_MOVE_M
        turned = abs(math.remainder(d[2] - d[3], 2.0 * math.pi)) > RESUME_TURN_RAD
        return None if moved or turned else last.search

    def _needs_global_plan(self, q: np.ndarray, goal_key: tuple, now: int) -> bool:
        if self.path is None or goal_key != self._path_goal:
            return True
        if self.unreachable:
            return False  # until the goal or the map changes
        if not self.path.ok:
            return now - self._path_utime >= GLOBAL_RETRY_S * 1e6
        return self._distance_to_path(q) > self.cfg.replan_distance

    @staticmethod
    def _person_path(path: GlobalPath) -> np.ndarray:
        xh, yh = person_position(Q(*path.waypoints.T))
        return np.column_stack([xh, yh])

    # --- no stalls ---------------------------------------------------------------------------
    def _watch_progress(self, q: np.ndarray, t: float, now: int) -> None:
        """Feed the progress monitor; on a stall, recover: replan from here, and on a second
        stall in a row also mark the place ahead as blocked (unless that place is the goal, or
        already marked). A stall is less than `min_advance_m` in `window_s`; with the robot on
        the plan's final pose, in `end_window_s` (waiting there brings the person no nearer:
        dead_end, person_off_axis and goal_by_wall_any_heading stood 10 s so); and the local
        MPC publishing no plan for `blocked_s` is one at once (paper_doorway seed 4 and
        long_corridor seed 1 stood 10 s on plans that intruded on the door's jamb)."""
        xh, yh = person_position(Q(*q))
        mon = self.progress
        cfg = self.cfg.progress
        mon.update(t, (float(xh), float(yh)))
        if mon.best >= cfg.min_advance_m:
            self._stalls_in_a_row = 0  # this plan got the pair moving again
        assert self.goal is not None and self.path is not None
        # On the plan's final pose: the robot within end_radius of it, the person level with
        # the end up to that and the leash's stretch (a pair passing that place earlier on is
        # not: the person is metres back along the plan then).
        at_end = (
            math.dist(q[:2], self.path.waypoints[-1, :2]) <= cfg.end_radius
            and mon.length - mon.best <= cfg.end_radius + self.params.max_stretch
        )
        window = cfg.end_window_s if at_end else cfg.window_s
        failing = 0.0 if self._failing_since is None else (now - self._failing_since) * 1e-6
        if failing >= cfg.blocked_s:
            stalled = f"no local plan for {failing:.1f} s ({self.last_reason})"
        elif mon.stalled(window):
            stalled = f"person advanced {mon.advance_in_window(window):.2f} m along the plan in "
            stalled += f"{window:.0f} s" + (" on the plan's final pose" if at_end else "")
        else:
            return
        stalled += (
            f" at ({xh:.2f}, {yh:.2f}), "
            f"{math.hypot(xh - self.goal.x, yh - self.goal.y):.2f} m from the goal"
        )
        self._failing_since = None
        self._stalls_in_a_row += 1
        x, y = mon.point_ahead((float(xh), float(yh)), cfg.avoid_ahead_m)
        # The place ahead is no detour's business when it is the goal itself.
        by_goal = (
            math.hypot(x - self.goal.x, y - self.goal.y) <= cfg.avoid_radius + self.goal.tolerance
        )
        known = any(math.hypot(x - ax, y - ay) < ar for ax, ay, ar in self.avoid)
        if self._stalls_in_a_row >= 2 and cfg.max_avoid > 0 and not by_goal and not known:
            self.avoid = [*self.avoid, (x, y, cfg.avoid_radius)][-cfg.max_avoid :]
            self._record("avoid", f"{stalled}; route around ({x:.2f}, {y:.2f})", now)
        else:
            self._record("replan", f"{stalled}; replanning from here", now)
        assert self._path_goal is not None
        # A fresh attempt: without a new window, a replan that failed (the pair then stands)
        # and the retry's plan 1 s later continued the stalled window, and the next stall came
        # at once, marking a blocked place after 3 s (paper_doorway seed 5).
        mon.restart_window()
        self._plan_path(q, now, self._path_goal, keep_window=False)

    def _record(self, kind: str, reason: str, now: int) -> None:
        self.recoveries.append(Recovery(round(now * 1e-6, 3), kind, reason))

    def _distance_to_path(self, q: np.ndarray) -> float:
        assert self.path is not None
        return float(np.min(np.linalg.norm(self.path.waypoints[:, :2] - q[:2], axis=1)))

    def _path_message(self, now: int) -> global_path_lcmt:
        assert self.path is not None and self.goal is not None
        p = self.path
        msg = global_path_lcmt()
        msg.utime, msg.goal_id, msg.status = now, self.goal_id, p.status
        msg.reason, msg.planner, msg.note = p.reason[:200], p.planner, p.note[:200]
        msg.plan_time_ms, msg.length = p.plan_time_ms, p.length
        msg.time_estimate_s = p.time_estimate_s if p.ok else 0.0
        msg.num_points = len(p.waypoints)
        msg.x, msg.y, msg.theta, msg.phi, msg.l = (p.waypoints[:, i].tolist() for i in range(5))
        msg.t = p.times.tolist()
        msg.valid = p.ok
        return msg

    def republish_path(self) -> None:
        if self._path_msg is not None:
            self._path_msg.utime = self.now_utime()
            self.publish("global_path", self._path_msg)

    # --- health ----------------------------------------------------------------------------
    def state(self) -> int:
        if self.last_plan is not None and self.last_plan.status in (
            STATUS_SAFE_STOP,
            STATUS_NO_PATH,
            STATUS_UNREACHABLE,
        ):
            return NodeState.DEGRADED
        return NodeState.RUNNING

    def status_detail(self) -> dict:
        t = np.asarray(self.solve_times, dtype=float)
        detail: dict = {
            "formulation": self.cfg.formulation,
            "solver": self.planner.name,
            "plans": self.plan_id,
            **self.counts,
            "global_replans": self.replans,
            "global_status": None if self.path is None else self.path.status,
            "global_reason": "" if self.path is None else self.path.reason,
            "plan_note": self.plan_note,
            "unreachable": self.unreachable,
            "progress_m": self.progress.best,
            "recovery_count": len(self.recoveries),
            "recoveries": [r.as_dict() for r in self.recoveries[-MAX_RECOVERIES_SHOWN:]],
            "last_reason": self.last_reason,
            "walk_offset_deg": math.degrees(self.walk.offset),
        }
        if t.size:
            detail.update(
                solve_p50_ms=float(np.percentile(t, 50)),
                solve_p95_ms=float(np.percentile(t, 95)),
                solve_max_ms=float(t.max()),
            )
        return detail

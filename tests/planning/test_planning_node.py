"""The planning node in lockstep, fed hybrid states by a small closed loop (domain.model driven
by the published plans), a goal and the map: the local plan contract, safe stops, replanning,
goal semantics (any heading, a relaxed heading said in the heartbeat, unreachable goals) and
the no-progress recoveries."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from domain.model import SLACK, TAUT, Q, person_position, step
from domain.occupancy_map import OccupancyGrid
from domain.scenario import Goal, Scenario
from evaluation.mission import goal_message
from evaluation.mission_log import MissionLog
from evaluation.mission_metrics import compute_metrics
from lcmtypes.global_path_lcmt import global_path_lcmt
from lcmtypes.hybrid_state_lcmt import hybrid_state_lcmt
from lcmtypes.local_plan_lcmt import local_plan_lcmt
from lcmtypes.process_status_lcmt import process_status_lcmt
from planning.node import PlanningNode
from planning.safe_plan import safe_stop_plan
from runtime.lockstep import LockstepRuntime
from runtime.node import Node, NodeState
from tests.conftest import SCENARIOS

DT = 0.02  # the feeder's hybrid_state period [s]
MAPS = Path(__file__).parent / "maps"


class PairFeeder(Node):
    """Stands in for perception: integrates the model under the newest plan's input and
    publishes `hybrid_state` at 50 Hz (until `silent`), the map once and the goal at 1 Hz."""

    def __init__(self, scenario: Scenario, goal: Goal) -> None:
        super().__init__("perception")
        self.params = scenario.model
        self.q = scenario.initial_q()
        self.mode = TAUT
        self.grid = OccupancyGrid.load(scenario.map_path)
        self.goal = goal
        self.plan: local_plan_lcmt | None = None
        self.silent = False
        self.nan = False
        self.frozen = False  # the pair does not move, whatever the plan says (a stall)
        self.subscribe("local_plan", self.on_plan)
        self.every(1 / DT, self.tick, name="tick")
        self.every(1.0, self.send_goal, name="goal")

    def on_start(self) -> None:
        self.publish("map", self.grid.to_lcm(self.now_utime()))

    def on_plan(self, msg: local_plan_lcmt) -> None:
        self.plan = msg

    def send_goal(self) -> None:
        self.publish("guide_goal", goal_message(self.goal, 1, self.now_utime()))

    def tick(self) -> None:
        u = np.zeros(3)
        if self.plan is not None and self.plan.num_knots:
            t = (self.now_utime() - self.plan.utime) * 1e-6
            k = int(np.searchsorted(self.plan.t, t, side="right")) - 1
            k = min(max(k, 0), self.plan.num_knots - 1)
            u = np.array([self.plan.vx[k], self.plan.vy[k], self.plan.omega[k]])
        if self.frozen:
            u = np.zeros(3)
        self.q, self.mode, tension = step(self.q, u, self.mode, DT, self.params)
        if self.silent:
            return
        msg = hybrid_state_lcmt()
        msg.utime = self.now_utime()
        msg.x, msg.y, msg.theta, msg.phi, msg.l = (float(v) for v in self.q)
        if self.nan:
            msg.y = float("nan")
        msg.mode, msg.tension, msg.valid = self.mode, tension, True
        self.publish("hybrid_state", msg)


def run(
    goal_xy: tuple[float, float],
    *,
    scenario: Path | None = None,
    **goal,
) -> tuple:
    """Feeder and planning node on a scenario's map (paper_doorway by default), toward a person
    goal at goal_xy (theta 0 unless given as theta=..., None for any heading)."""
    scenario_ = Scenario.load(scenario or SCENARIOS / "paper_doorway")
    feeder = PairFeeder(scenario_, Goal(*goal_xy, **{"theta": 0.0, **goal}))
    node = PlanningNode.from_scenario(scenario_, seed=0)
    rt = LockstepRuntime([feeder, node], record=True)
    plans: list[local_plan_lcmt] = []
    paths: list[global_path_lcmt] = []
    status: list[process_status_lcmt] = []
    states: set[int] = set()
    rt.listen("local_plan", lambda c, d: plans.append(local_plan_lcmt.decode(d)))
    rt.listen("global_path", lambda c, d: paths.append(global_path_lcmt.decode(d)))
    rt.listen("status_planning", lambda c, d: status.append(process_status_lcmt.decode(d)))
    rt.listen("hybrid_state", lambda c, d: states.add(hybrid_state_lcmt.decode(d).utime))
    return rt, feeder, node, plans, paths, status, states


@pytest.fixture(scope="module")
def guided():
    """3 s of guiding toward the paper goal, then perception goes silent for 1 s."""
    rt, feeder, _node, plans, paths, status, states = run((16.5, 8.4))
    rt.run_for(3.0)
    n_guided = len(plans)
    x_guided = float(feeder.q[0])
    feeder.silent = True
    rt.run_for(1.0)
    return plans, n_guided, x_guided, paths, status, states


def test_local_plans_at_10_hz_follow_the_contract(guided):
    plans, n_guided, x_guided, paths, _status, states = guided
    guiding = plans[:n_guided]
    assert 29 <= len(guiding) <= 32  # 10 Hz for 3 s (t = 0 ... 3.0)
    ids = [p.plan_id for p in plans]
    assert ids == sorted(ids) and len(set(ids)) == len(ids)
    ok = [p for p in guiding if p.status == local_plan_lcmt.OK]
    assert len(ok) >= 0.9 * len(guiding[1:])  # the first tick may precede the first state
    for p in ok:
        assert p.utime in states  # the plan starts from a published hybrid state
        assert p.num_knots > 2 and p.t[0] == 0.0 and np.all(np.diff(p.t) > 0)
        assert p.solver and p.iterations >= 0 and np.isfinite(p.cost) and p.solve_time_ms > 0
        assert set(p.mode) <= {SLACK, TAUT}
        assert np.isfinite(np.array([p.x, p.y, p.vx, p.force])).all()
    assert x_guided > 4.5  # the robot was led forward along the corridor
    assert paths and paths[0].status == global_path_lcmt.OK and paths[0].num_points > 10


def test_stale_state_gives_a_safe_stop_plan(guided):
    plans, n_guided, _, _, status, _ = guided
    late = plans[n_guided:]
    stale = [p for p in late if "stale" in p.reason]
    assert len(stale) >= 6  # after 0.3 s of silence, every plan
    assert all(p.status == local_plan_lcmt.SAFE_STOP for p in stale)
    last = stale[-1]
    speeds = np.hypot(last.vx, last.vy)
    assert np.all(np.diff(speeds) <= 1e-6) and speeds[-1] == 0.0  # decelerating to a stop
    detail = json.loads(status[-1].detail)
    assert detail["safe_stop"] >= 6 and "stale" in detail["last_reason"]
    assert status[-1].state == NodeState.DEGRADED


def test_goal_reached_and_nan_state():
    # The person starts at (2.8, 4.7): a goal there is reached at once.
    rt, feeder, _node, plans, _, _, _ = run((2.9, 4.7))
    rt.run_for(0.5)
    reached = [p for p in plans if p.status == local_plan_lcmt.GOAL_REACHED]
    assert reached and all(np.all(np.array(p.vx) == 0.0) for p in reached)
    feeder.nan = True
    rt.run_for(0.3)
    assert plans[-1].status == local_plan_lcmt.SAFE_STOP and "non-finite" in plans[-1].reason


def test_straying_from_the_path_replans_it():
    rt, feeder, node, _, paths, _, _ = run((16.5, 8.4))
    rt.run_for(0.5)
    assert node.replans == 1
    feeder.q[:2] = (5.0, 5.3)  # 0.6 m beside the path in the first room: still free
    rt.run_for(0.3)
    assert node.replans == 1  # within replan_distance (0.8 m): keep the path
    feeder.q[:2] = (5.0, 6.5)  # 1.4 m off: replan from here
    rt.run_for(0.3)
    assert node.replans == 2 and paths[-1].status == global_path_lcmt.OK
    assert abs(paths[-1].x[0] - 5.0) < 0.2 and abs(paths[-1].y[0] - 6.5) < 0.2


# --- goal semantics ---------------------------------------------------------------------------
# A person goal 0.5 m below a room's upper wall: facing it (pi/2), or straight from the start
# (0.35 rad), the robot (l0 = 1.2 m ahead of the person) would stand in or by the wall.
BY_WALL = SCENARIOS / "goal_heading_into_wall"
BY_WALL_GOAL = (7.5, 5.3)


def person_end(path: global_path_lcmt) -> tuple[float, float]:
    return person_position(Q(path.x[-1], path.y[-1], path.theta[-1], path.phi[-1], path.l[-1]))


def test_a_goal_without_heading_is_planned_to_any_heading_without_a_note():
    rt, _feeder, node, _plans, paths, status, _ = run(BY_WALL_GOAL, scenario=BY_WALL, theta=None)
    rt.run_for(1.15)  # the heartbeat at 1 s comes before the plan tick at 1 s
    assert node.goal is not None and node.goal.theta is None
    assert paths[-1].status == global_path_lcmt.OK, paths[-1].reason
    assert math.dist(person_end(paths[-1]), BY_WALL_GOAL) < 0.05  # the person ends at the goal
    assert json.loads(status[-1].detail)["plan_note"] == ""


def test_an_infeasible_heading_is_relaxed_and_the_heartbeat_says_so():
    rt, _feeder, node, _plans, paths, status, _ = run(BY_WALL_GOAL, scenario=BY_WALL, theta=1.5708)
    rt.run_for(1.15)  # the heartbeat at 1 s comes before the plan tick at 1 s
    assert node.goal is not None and node.goal.theta == pytest.approx(1.5708)
    assert paths[-1].status == global_path_lcmt.OK, paths[-1].reason
    assert math.dist(person_end(paths[-1]), BY_WALL_GOAL) < 0.05
    note = json.loads(status[-1].detail)["plan_note"]
    assert note.startswith("heading 1.57 infeasible: planned to heading"), note
    assert abs(math.remainder(paths[-1].theta[-1] - 1.5708, 2 * math.pi)) > 0.3


@pytest.mark.parametrize(
    ("where", "scenario", "goal_xy"),
    [
        ("inside a wall", SCENARIOS / "paper_doorway", (7.9, 2.0)),  # the first doorway's wall
        ("off the map", SCENARIOS / "paper_doorway", (30.0, 5.0)),
        ("behind a 0.3 m gap", MAPS / "narrow_doorway", (7.0, 2.5)),
        # the person's passage exists; the pair's lattice is exhausted (a proof, not a budget)
        ("round a corner too tight for the pair", MAPS / "tight_junction", (7.2, 6.5)),
    ],
)
def test_an_unreachable_goal_is_said_at_once_and_not_retried(where, scenario, goal_xy):
    rt, _feeder, node, plans, paths, status, _ = run(goal_xy, scenario=scenario, theta=None)
    rt.run_for(0.25)
    first = next(p for p in plans if p.status != local_plan_lcmt.SAFE_STOP)
    assert first.status == local_plan_lcmt.UNREACHABLE, (where, first.reason)
    assert first.reason.startswith("goal unreachable: ") and paths[-1].reason in first.reason
    assert first.utime <= 0.2e6  # the first tick with a state and a goal
    rt.run_for(3.0)
    assert node.replans == 1  # a definite failure is not retried
    assert all(p.status == local_plan_lcmt.UNREACHABLE for p in plans[-30:])
    assert all(np.all(np.array(p.vx) == 0.0) for p in plans[-30:])  # standing still
    detail = json.loads(status[-1].detail)
    assert detail["unreachable"] == first.reason and status[-1].state == NodeState.DEGRADED


def test_a_pair_pinched_mid_mission_is_not_told_its_goal_is_unreachable():
    # door_straight_080: routed from the start; then the pair stands where the lattice is
    # exhausted after 7 states and no back-off helps (tests/planning/test_global_planner.py).
    # That proves nothing about the goal, which had a route: no `unreachable`, a retry.
    scenario = SCENARIOS / "door_straight_080"
    rt, feeder, node, plans, paths, status, _ = run((11.0, 4.0), scenario=scenario, theta=None)
    rt.run_for(0.5)
    assert paths[-1].status == global_path_lcmt.OK
    feeder.q, feeder.mode = np.array([7.524, 4.108, 0.252, -0.099, 1.033]), SLACK
    feeder.frozen = True
    rt.run_for(0.1)
    node._plan_path(feeder.q, node.now_utime(), (node.goal_id, node.goal), keep_window=False)
    rt.run_for(2.0)
    assert paths[-1].status == global_path_lcmt.UNREACHABLE and "exhausted" in paths[-1].reason
    assert node.unreachable == "" and plans[-1].status == local_plan_lcmt.NO_PATH
    assert node.replans >= 3  # retried every second
    pinched = [r for r in node.recoveries if "the pair is pinched" in r.reason]
    assert len(pinched) == 1  # said once
    assert json.loads(status[-1].detail)["unreachable"] == ""


def test_a_search_cut_short_by_its_budget_is_resumed_on_the_retry():
    # paper_doorway's route takes the lattice ~2400 expansions; with a budget of 1000 a plan,
    # the first search is cut short (no path yet, retried) and each retry, the pair standing,
    # goes on with it instead of repeating it, until the route is found.
    rt, _feeder, node, plans, paths, _status, _ = run((16.5, 8.4))
    planner = dataclasses.replace(node.cfg.global_planner, max_expansions=1000)
    node.cfg = dataclasses.replace(node.cfg, global_planner=planner)
    rt.run_for(6.15)
    reasons = list(dict.fromkeys(p.reason for p in paths if p.status != global_path_lcmt.OK))
    assert len(reasons) >= 2
    counts = [1000 * (i + 1) for i in range(len(reasons))]  # adding up: resumed, not repeated
    assert reasons == [f"no path found within {n} expansions" for n in counts]
    assert paths[-1].status == global_path_lcmt.OK and node.replans == len(reasons) + 1
    waiting = [p for p in plans if p.utime < 1e6 * len(reasons)]
    assert waiting and all(p.status == local_plan_lcmt.NO_PATH for p in waiting)  # standing
    assert plans[-1].status == local_plan_lcmt.OK


# --- no stalls --------------------------------------------------------------------------------
def test_a_stalled_pair_is_recovered_and_every_recovery_is_counted(tmp_path):
    """The pair stops moving (frozen, whatever the plans say): after 10 s without progress the
    node replans from where it stands; after 10 s more it marks the place ahead as blocked and
    plans around it. Both are in the heartbeat and in metrics.json."""
    rt, feeder, node, _plans, paths, status, _ = run((16.5, 8.4))
    feeder.frozen = True
    rt.run_for(9.5)
    assert node.recoveries == [] and node.replans == 1
    rt.run_for(1.0)
    assert [r.kind for r in node.recoveries] == ["replan"] and node.replans == 2
    assert 10.0 <= node.recoveries[0].t <= 10.5
    assert "advanced 0.00 m along the plan in 10 s" in node.recoveries[0].reason
    rt.run_for(11.0)  # the next 10 s window starts at the first tick on the new plan
    assert [r.kind for r in node.recoveries] == ["replan", "avoid"] and node.replans == 3
    assert len(node.avoid) == 1 and paths[-1].status == global_path_lcmt.OK
    ax, ay, ar = node.avoid[0]
    xh, yh = person_position(Q(*feeder.q))
    assert ar == 0.5 and 0.95 <= math.hypot(ax - xh, ay - yh) <= 1.05  # 1 m ahead on the plan
    rt.run_for(1.0)
    detail = json.loads(status[-1].detail)
    assert detail["recovery_count"] == 2
    assert [r["kind"] for r in detail["recoveries"]] == ["replan", "avoid"]
    # metrics.json reads them from the log
    rt.write_log(tmp_path / "run.lcmlog")
    metrics = compute_metrics(MissionLog.load(tmp_path / "run.lcmlog"))
    assert metrics["recovery_count"] == 2
    assert [r["kind"] for r in metrics["recoveries"]] == ["replan", "avoid"]
    assert metrics["recoveries"][0]["t"] == node.recoveries[0].t


def test_a_pair_on_the_plan_end_with_the_person_beside_the_goal_is_recovered():
    """The stall of dead_end and goal_by_wall_any_heading: the robot on the plan's final pose,
    the person 0.5 m beside the goal (level with the plan's end), where the local MPC holds the
    robot. Waiting there brings the person no nearer: the node replans from there after
    `end_window_s` (3 s), not the 10 s window, and the pair follows that plan (a slack
    repositioning that ends beside where it began, then a pull) toward the goal. (With warm
    solves run to convergence, 12-18, the pull here starts 2 s later than with one-iteration
    ones: 8 s after the replan instead of 5.5.)"""
    goal = (3.5, 4.0)
    rt, feeder, node, _plans, paths, _status, _ = run(goal, scenario=SCENARIOS / "dead_end")
    rt.run_for(0.15)
    p = paths[-1]
    feeder.q = np.array([p.x[-1], p.y[-1], p.theta[-1], p.phi[-1] + 0.45, p.l[-1]])
    d0 = math.dist(person_position(Q(*feeder.q)), goal)
    assert 0.45 < d0 < 0.6
    rt.run_for(2.5)
    assert node.recoveries == []
    rt.run_for(1.0)
    assert [r.kind for r in node.recoveries] == ["replan"] and node.replans == 2
    reason = node.recoveries[0].reason
    assert "advanced 0.00 m along the plan in 3 s on the plan's final pose" in reason
    assert "m from the goal" in reason
    rt.run_for(8.0)
    assert math.dist(person_position(Q(*feeder.q)), goal) < d0 - 0.1


def test_a_local_mpc_without_a_plan_for_3_s_is_recovered_at_once(monkeypatch):
    """paper_doorway seed 4 and long_corridor seed 1: every local plan intruded on a door jamb
    and the pair stood in safe stops for 10 s before the progress window ran out. Failed local
    plans for `blocked_s` (3 s) in a row are a stall: the node replans from there."""
    rt, _feeder, node, *_ = run((16.5, 8.4))
    rt.run_for(1.0)
    assert node.recoveries == []

    def intruding(q, mode, *args, **kwargs):
        return safe_stop_plan(
            np.asarray(q), mode, np.zeros(3), node.params, node.cfg.safe, "plan intrudes"
        )

    monkeypatch.setattr(node.planner, "solve", intruding)
    rt.run_for(2.8)
    assert node.recoveries == []
    rt.run_for(0.5)
    assert [r.kind for r in node.recoveries] == ["replan"] and node.replans == 2
    assert "no local plan for 3.0 s (plan intrudes)" in node.recoveries[0].reason


def test_a_moving_pair_needs_no_recovery():
    rt, feeder, node, *_ = run((16.5, 8.4))
    rt.run_for(12.0)
    assert feeder.q[0] > 8.0 and node.recoveries == []

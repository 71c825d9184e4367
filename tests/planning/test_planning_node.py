"""The planning node in lockstep on the paper_doorway map, fed hybrid states by a small
closed loop (core.model driven by the published plans), a goal and the map."""

from __future__ import annotations

import json

import numpy as np
import pytest

from core.model import TAUT, step
from core.node import Node
from core.occupancy_map import OccupancyGrid
from core.runtime_lockstep import LockstepRuntime
from core.scenario import Scenario
from lcmtypes.global_path_lcmt import global_path_lcmt
from lcmtypes.guide_goal_lcmt import guide_goal_lcmt
from lcmtypes.hybrid_state_lcmt import hybrid_state_lcmt
from lcmtypes.local_plan_lcmt import local_plan_lcmt
from lcmtypes.process_status_lcmt import process_status_lcmt
from planning.node import PlanningNode
from tests.conftest import SCENARIOS

DT = 0.02  # the feeder's hybrid_state period [s]


class PairFeeder(Node):
    """Stands in for perception: integrates the model under the newest plan's input and
    publishes `hybrid_state` at 50 Hz (until `silent`), the map once and the goal at 1 Hz."""

    def __init__(self, scenario: Scenario, goal_xy: tuple[float, float]) -> None:
        super().__init__("perception")
        self.params = scenario.model
        self.q = scenario.initial_q()
        self.mode = TAUT
        self.grid = OccupancyGrid.load(scenario.map_path)
        self.goal_xy = goal_xy
        self.plan: local_plan_lcmt | None = None
        self.silent = False
        self.nan = False
        self.subscribe("local_plan", self.on_plan)
        self.every(1 / DT, self.tick, name="tick")
        self.every(1.0, self.send_goal, name="goal")

    def on_start(self) -> None:
        self.publish("map", self.grid.to_lcm(self.now_utime()))

    def on_plan(self, msg: local_plan_lcmt) -> None:
        self.plan = msg

    def send_goal(self) -> None:
        g = guide_goal_lcmt()
        g.utime, g.goal_id = self.now_utime(), 1
        g.x, g.y = self.goal_xy
        g.theta, g.tolerance, g.valid = 0.0, 0.5, True
        self.publish("guide_goal", g)

    def tick(self) -> None:
        u = np.zeros(3)
        if self.plan is not None and self.plan.num_knots:
            t = (self.now_utime() - self.plan.utime) * 1e-6
            k = int(np.searchsorted(self.plan.t, t, side="right")) - 1
            k = min(max(k, 0), self.plan.num_knots - 1)
            u = np.array([self.plan.vx[k], self.plan.vy[k], self.plan.omega[k]])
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


def run(goal_xy: tuple[float, float]) -> tuple:
    scenario = Scenario.load(SCENARIOS / "paper_doorway")
    feeder = PairFeeder(scenario, goal_xy)
    node = PlanningNode.from_scenario(scenario, seed=0)
    rt = LockstepRuntime([feeder, node])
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
    ok = [p for p in guiding if p.status == 0]
    assert len(ok) >= 0.9 * len(guiding[1:])  # the first tick may precede the first state
    for p in ok:
        assert p.utime in states  # the plan starts from a published hybrid state
        assert p.num_knots > 2 and p.t[0] == 0.0 and np.all(np.diff(p.t) > 0)
        assert p.solver and p.iterations >= 0 and np.isfinite(p.cost) and p.solve_time_ms > 0
        assert set(p.mode) <= {0, 1}
        assert np.isfinite(np.array([p.x, p.y, p.vx, p.force])).all()
    assert x_guided > 4.5  # the robot was led forward along the corridor
    assert paths and paths[0].status == 0 and paths[0].num_points > 10


def test_stale_state_gives_a_safe_stop_plan(guided):
    plans, n_guided, _, _, status, _ = guided
    late = plans[n_guided:]
    stale = [p for p in late if "stale" in p.reason]
    assert len(stale) >= 6  # after 0.3 s of silence, every plan
    assert all(p.status == 1 for p in stale)
    last = stale[-1]
    speeds = np.hypot(last.vx, last.vy)
    assert np.all(np.diff(speeds) <= 1e-6) and speeds[-1] == 0.0  # decelerating to a stop
    detail = json.loads(status[-1].detail)
    assert detail["safe_stop"] >= 6 and "stale" in detail["last_reason"]
    assert status[-1].state == 2  # degraded


def test_goal_reached_and_nan_state():
    # The person starts at (2.8, 4.7): a goal there is reached at once.
    rt, feeder, _node, plans, _, _, _ = run((2.9, 4.7))
    rt.run_for(0.5)
    reached = [p for p in plans if p.status == 2]
    assert reached and all(np.all(np.array(p.vx) == 0.0) for p in reached)
    feeder.nan = True
    rt.run_for(0.3)
    assert plans[-1].status == 1 and "non-finite" in plans[-1].reason


def test_straying_from_the_path_replans_it():
    rt, feeder, node, _, paths, _, _ = run((16.5, 8.4))
    rt.run_for(0.5)
    assert node.replans == 1
    feeder.q[:2] = (5.0, 5.3)  # 0.6 m beside the path in the first room: still free
    rt.run_for(0.3)
    assert node.replans == 1  # within replan_distance (0.8 m): keep the path
    feeder.q[:2] = (5.0, 6.5)  # 1.4 m off: replan from here
    rt.run_for(0.3)
    assert node.replans == 2 and paths[-1].status == 0
    assert abs(paths[-1].x[0] - 5.0) < 0.2 and abs(paths[-1].y[0] - 6.5) < 0.2

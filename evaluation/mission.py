"""The mission monitor (the launcher's node): publishes the scenario's goal and decides when a
guided mission is over — the person reached the goal, a collision, a timeout, the goal is
unreachable (planning says so with `local_plan_lcmt.UNREACHABLE`: a goal inside a wall, off
the map or behind no passage wide enough; transient planning failures are retried, not final),
or a fault the stack could not recover from (`failed`, decided by the launcher's supervision).
It also collects what planning reports in its heartbeat (a relaxed goal, recoveries) as
events for the terminal.

The goal goes out once, with an id, when every peer has said hello; it is sent again only when
it changes (a new id) or when planning says it has none (planning restarted, or the one message
was lost). Peers' heartbeats are kept so the progress line names a degraded process and why.

In simulation it judges by `sim_ground_truth` (evaluation only; the stack never reads it); on a
real robot, where there is no ground truth, by perception's `human_state`.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

from domain.model import MODE_NAMES, SLACK, TAUT
from domain.scenario import Goal, Scenario
from lcmtypes.guide_goal_lcmt import guide_goal_lcmt
from lcmtypes.human_state_lcmt import human_state_lcmt
from lcmtypes.hybrid_state_lcmt import hybrid_state_lcmt
from lcmtypes.local_plan_lcmt import local_plan_lcmt
from lcmtypes.process_status_lcmt import process_status_lcmt
from lcmtypes.sim_ground_truth_lcmt import sim_ground_truth_lcmt
from planning.safe_plan import status_name
from runtime.input_bounds import process_status_check
from runtime.node import Node, NodeState
from runtime.services import status_channel

GOAL_ID = 1
MONITOR_RATE_HZ = 10.0
GOAL_RESEND_MIN_S = 1.0  # planning saying "no goal" gets the goal again at most this often [s]
NO_GOAL_REASON = "no goal"  # planning's safe-stop reason while it has no goal


class Outcome:
    """How a mission ended, as `metrics.json` and the launcher's heartbeat name it (names, not
    codes: the outcome travels as JSON, and LCM constants can only be numbers)."""

    SUCCESS = "success"
    TIMEOUT = "timeout"
    COLLISION = "collision"
    UNREACHABLE = "unreachable"
    FAILED = "failed"  # a fault the stack could not recover from; the reason names it
    INTERRUPTED = "interrupted"  # stopped by the user (Ctrl-C) before any of the above


def goal_message(goal: Goal, goal_id: int, utime: int) -> guide_goal_lcmt:
    """The `guide_goal_lcmt` of a scenario goal (theta omitted: any heading)."""
    msg = guide_goal_lcmt()
    msg.utime, msg.goal_id = utime, goal_id
    msg.x, msg.y, msg.tolerance = goal.x, goal.y, goal.tolerance
    msg.has_theta = goal.theta is not None
    msg.theta = 0.0 if goal.theta is None else goal.theta
    msg.valid = True
    return msg


@dataclass
class Progress:
    """What the terminal shows while a mission runs."""

    elapsed_s: float = 0.0
    person_to_goal_m: float = math.nan
    mode: str = "-"
    tension_n: float = math.nan
    plans_per_s: float = 0.0
    plan_status: str = "-"


class MissionNode(Node):
    main_task = "monitor"

    def __init__(
        self, scenario: Scenario, *, ground_truth: bool = True, peers: tuple[str, ...] = ()
    ) -> None:
        super().__init__("launcher")
        self.scenario = scenario
        self.ground_truth = ground_truth
        self._waiting_for = set(peers)  # the goal goes out once every peer has said hello
        self.outcome: str | None = None
        self.outcome_reason = ""
        self.progress = Progress()
        self._start_utime: int | None = None
        self._plan_times: list[int] = []
        self._person: tuple[float, float] | None = None
        self.events: list[str] = []  # lines for the terminal, oldest first (see take_events)
        self._events_taken = 0
        self._planning_note = ""
        self._recoveries_seen = 0
        self.goal = scenario.goal
        self.goal_id = GOAL_ID
        self.goals_sent = 0
        self._goal_sent_utime: int | None = None
        self.peer_status: dict[str, process_status_lcmt] = {}
        self._new_bad: dict[str, int] = {}  # malformed messages a peer dropped since its last
        self.every(MONITOR_RATE_HZ, self.monitor, name="monitor")
        self.subscribe("hybrid_state", self.on_hybrid_state)
        self.subscribe("local_plan", self.on_local_plan)
        if ground_truth:
            self.subscribe("sim_ground_truth", self.on_ground_truth)
        else:
            self.subscribe("human_state", self.on_human_state)
        for peer in peers:
            self.subscribe(
                status_channel(peer), self.on_peer_status, check=process_status_check(peer)
            )

    @property
    def started(self) -> bool:
        return not self._waiting_for

    @property
    def start_utime(self) -> int | None:
        """When the mission started (the goal first went out), on the runtime's clock."""
        return self._start_utime

    def on_peer_status(self, msg: process_status_lcmt) -> None:
        self._waiting_for.discard(msg.name)
        old = self.peer_status.get(msg.name)
        self.peer_status[msg.name] = msg
        self._new_bad[msg.name] = _bad_messages(msg) - (_bad_messages(old) if old else 0)
        if msg.name == "planning":
            self._planning_events(msg.detail)

    def change_goal(self, goal: Goal) -> None:
        """A new destination mid-mission: a new id, sent at once; arrival is judged on it."""
        self.goal, self.goal_id = goal, self.goal_id + 1
        self.publish_goal()

    def _planning_events(self, detail_json: str) -> None:
        """A new goal note (what the planner relaxed) and each new recovery become events."""
        try:
            detail = json.loads(detail_json or "{}")
        except json.JSONDecodeError:
            return
        note = detail.get("plan_note") or ""
        if note and note != self._planning_note:
            self.events.append(f"planning: {note}")
        self._planning_note = note
        count = int(detail.get("recovery_count", 0))
        recent = detail.get("recoveries", [])
        start = 0.0 if self._start_utime is None else self._start_utime * 1e-6
        for r in recent[max(0, len(recent) - (count - self._recoveries_seen)) :]:
            t = r.get("t", start) - start  # the node's clock, shown from the mission's start
            self.events.append(
                f"planning: recovery {r.get('kind')} at t={t:.1f}s: {r.get('reason')}"
            )
        self._recoveries_seen = max(self._recoveries_seen, count)

    def take_events(self) -> list[str]:
        """The events not taken yet (the terminal prints each once)."""
        new = self.events[self._events_taken :]
        self._events_taken = len(self.events)
        return new

    def publish_goal(self) -> None:
        if not self.started:
            return
        g = self.goal
        self.goals_sent += 1
        self._goal_sent_utime = self.now_utime()
        self.publish("guide_goal", goal_message(g, self.goal_id, self.now_utime()))

    def on_ground_truth(self, gt: sim_ground_truth_lcmt) -> None:
        self._person = (gt.person_x, gt.person_y)
        if gt.robot_collisions or gt.person_collisions:
            who = "robot" if gt.last_collision_who == 0 else "person"
            self.finish(
                Outcome.COLLISION,
                f"{who} touched a wall at ({gt.last_collision_x:.2f}, {gt.last_collision_y:.2f})",
            )

    def on_human_state(self, msg: human_state_lcmt) -> None:
        if msg.valid:
            self._person = (msg.x, msg.y)

    def on_hybrid_state(self, msg: hybrid_state_lcmt) -> None:
        self.progress.mode = MODE_NAMES[TAUT if msg.mode == TAUT else SLACK]
        self.progress.tension_n = msg.tension

    def on_local_plan(self, msg: local_plan_lcmt) -> None:
        self._plan_times.append(self.now_utime())
        del self._plan_times[:-20]
        self.progress.plan_status = status_name(msg.status)
        if msg.status == local_plan_lcmt.UNREACHABLE and self.started:
            self.finish(Outcome.UNREACHABLE, msg.reason or "planning: goal unreachable")
        if (
            msg.status == local_plan_lcmt.SAFE_STOP
            and msg.reason == NO_GOAL_REASON
            and self._start_utime is not None
        ):
            last = self._goal_sent_utime
            if last is None or self.now_utime() - last >= GOAL_RESEND_MIN_S * 1e6:
                self.publish_goal()  # planning restarted, or the goal message was lost

    def monitor(self) -> None:
        if not self.started:
            return
        now = self.now_utime()
        if self._start_utime is None:
            self._start_utime = now
            self.publish_goal()
        p = self.progress
        p.elapsed_s = (now - self._start_utime) * 1e-6
        recent = [t for t in self._plan_times if now - t <= 2_000_000]
        p.plans_per_s = len(recent) / 2.0
        if self._person is not None:
            g = self.goal
            p.person_to_goal_m = math.hypot(self._person[0] - g.x, self._person[1] - g.y)
            if p.person_to_goal_m <= g.tolerance:
                self.finish(Outcome.SUCCESS, f"person reached the goal in {p.elapsed_s:.1f} s")
        if p.elapsed_s >= self.scenario.timeout_s:
            self.finish(Outcome.TIMEOUT, f"no arrival within {self.scenario.timeout_s:.0f} s")

    def finish(self, outcome: str, reason: str) -> None:
        if self.outcome is None:
            self.outcome, self.outcome_reason = outcome, reason

    def status_detail(self) -> dict:
        return {
            "outcome": self.outcome,
            "reason": self.outcome_reason,
            "goal_id": self.goal_id,
            "goals_sent": self.goals_sent,
            **vars(self.progress),
        }

    def peer_problems(self) -> list[str]:
        """One short phrase per degraded or failing peer, from its last heartbeat."""
        out = []
        for name, msg in sorted(self.peer_status.items()):
            if msg.state in (NodeState.DEGRADED, NodeState.ERROR):
                out.append(f"{name} {NodeState.NAMES[msg.state]}: {_why(msg)}")
            if self._new_bad.get(name, 0) > 0:
                out.append(f"{name} dropped {self._new_bad[name]} bad messages ({msg.last_error})")
        return out

    def progress_line(self) -> str:
        p = self.progress
        line = (
            f"t={p.elapsed_s:6.1f}s  person->goal={p.person_to_goal_m:5.2f}m  leash={p.mode:5s}  "
            f"F={p.tension_n:5.1f}N  plans={p.plans_per_s:4.1f}/s  plan={p.plan_status}"
        )
        problems = self.peer_problems()
        return line + ("  | " + "; ".join(problems) if problems else "")


def _bad_messages(msg: process_status_lcmt) -> int:
    """Messages a peer dropped: undecodable, non-finite or out of range."""
    return msg.decode_errors + msg.nonfinite_drops + msg.out_of_range_drops


def _why(msg: process_status_lcmt) -> str:
    """The reason a heartbeat gives: its detail's reason (control's override), else the last
    error."""
    try:
        detail = json.loads(msg.detail)
        reason = detail.get("reason") or detail.get("last_reason") or ""
    except (ValueError, AttributeError):
        reason = ""
    return str(reason or msg.last_error or "no reason given")[:120]

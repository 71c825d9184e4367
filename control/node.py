"""The control process (issue 6, architecture §2): at 100 Hz, the command for *now* from the
newest local plan, through the safety layer and the acceleration limits, to the robot.

Every tick publishes `interface` (the Mini Cheetah's `gamepad_lcmt`) and `velocity_command`
(the same command with what the plan asked, the plan id, the planned mode and the override),
also when stopped, so the robot always hears a live command (a zero rather than silence).
When the process stops it sends one last zero: the robot keeps the last gamepad values it got.

Stopping is prompt: an e-stop is answered at once, from the message handler, and any doubt about
the inputs gives a zero (control.safety), which the robot's filters turn into standstill within
about 90 ms. Resuming is gentle: after any stop or stall the acceleration limiter starts again
from the velocity the robot reports, never from a command held from before the gap. Every
command is clipped to the model's input limits where it is sent, and clipping is counted.
"""

from __future__ import annotations

from control.config import ControlConfig
from control.gamepad import to_gamepad
from control.plan_follower import ZERO, AccelLimiter, Plan, PlanSample
from control.safety import (
    Action,
    EStopLatch,
    Override,
    Rejection,
    Verdict,
    assess,
    check_plan,
    clamp_to_limits,
)
from control.timing import RollingWindow
from domain.model import ModelParams, U
from domain.scenario import Scenario
from lcmtypes.estop_lcmt import estop_lcmt
from lcmtypes.hybrid_state_lcmt import hybrid_state_lcmt
from lcmtypes.local_plan_lcmt import local_plan_lcmt
from lcmtypes.state_estimator_lcmt import state_estimator_lcmt
from lcmtypes.velocity_command_lcmt import velocity_command_lcmt
from runtime.node import Node, NodeState

#: Overrides that are normal operation, not a degraded stack.
_NORMAL = {
    Override.NONE,
    Override.TENSION_HIGH,
    Override.NO_PLAN,
    Override.GOAL_REACHED,
    Override.STARTING,
}
_MAX_DT_S = 0.1  # a tick after a longer stall still moves the command only this much time [s]
_CLOCK_JUMP_S = 10.0  # a longer (or negative) gap is the clock being reset, not a tick [s]
_LATENCY_WINDOW = 600  # plans kept for the arrival-to-command latency statistics
_GAP_PERIODS = 3.0  # a tick this many periods after the last one follows a stall [-]
_CLIP_TOLERANCE = 1e-9  # a command moved more than this by the final clip counts as clipped


class ControlNode(Node):
    main_task = "tick"

    def __init__(self, cfg: ControlConfig, params: ModelParams) -> None:
        super().__init__("control")
        self.cfg = cfg
        self.params = params
        self.limiter = AccelLimiter(cfg.max_accel, cfg.max_yaw_accel)
        self.estop = EStopLatch()
        self.plan: Plan | None = None
        self.rejection: Rejection | None = None
        self.hybrid: hybrid_state_lcmt | None = None
        self.robot: state_estimator_lcmt | None = None
        self.verdict = Verdict(Override.NO_PLAN, "not started")
        self.plans_received = 0
        self.plans_accepted = 0
        self.rejections: dict[str, int] = {}
        self.last_rejection = ""
        self.periods = RollingWindow(round(cfg.stats_window_s * cfg.rate_hz))
        self.plan_latency = RollingWindow(_LATENCY_WINDOW)
        self._last_tick_utime: int | None = None
        self._start_utime: int | None = None
        self._plan_used = True
        self._resume_from_robot = True  # the next followed command starts from the robot's speed
        self.commands_clipped = 0
        # Plans are checked for NaN here, so that they count as rejected plans.
        self.subscribe("local_plan", self.on_plan, allow_nonfinite=True)
        self.subscribe("hybrid_state", self.on_hybrid_state)
        self.subscribe("state_estimator", self.on_robot_state)
        self.subscribe("estop", self.on_estop)
        self.every(cfg.rate_hz, self.tick, name="tick")

    @classmethod
    def from_scenario(cls, scenario: Scenario, *, seed: int) -> ControlNode:
        del seed  # control is deterministic
        return cls(scenario.section("control", ControlConfig), scenario.model)

    # --- inputs ------------------------------------------------------------------------
    def on_plan(self, msg: local_plan_lcmt) -> None:
        self.plans_received += 1
        now = self.now_utime()
        rejection = check_plan(msg, now, self.plan, self.params, self.cfg)
        if rejection is not None:
            self.rejection = rejection
            self.rejections[rejection.kind] = self.rejections.get(rejection.kind, 0) + 1
            self.last_rejection = self.last_error = str(rejection)
            return
        self.plan = Plan.from_msg(msg, now)
        self.rejection = None
        self.plans_accepted += 1
        self._plan_used = False

    def on_hybrid_state(self, msg: hybrid_state_lcmt) -> None:
        self.hybrid = msg

    def on_robot_state(self, msg: state_estimator_lcmt) -> None:
        self.robot = msg  # its liveness (runtime.health) is what the safety layer checks

    def on_estop(self, msg: estop_lcmt) -> None:
        self.estop.on_message(msg.engage, msg.release, msg.source)
        if msg.engage:  # answered now, not at the next tick
            self.verdict = Verdict(Override.ESTOP, "e-stop latched")
            self._resume_from_robot = True
            self._send(self.now_utime(), self.limiter.reset(), None, self.verdict)

    def on_start(self) -> None:
        self._start_utime = self.now_utime()

    # --- the 100 Hz tick -----------------------------------------------------------------
    def tick(self) -> None:
        now = self.now_utime()
        period = self._measure_period(now)
        if period > _GAP_PERIODS * self.cfg.period_s:
            self._resume_from_robot = True  # this process stalled: what it held is stale
        dt = min(period, _MAX_DT_S)
        robot_alive = self.health["state_estimator"].alive(now)
        self.verdict = self._starting(now) or assess(
            now,
            plan=self.plan,
            rejection=self.rejection,
            state=self.hybrid,
            robot_alive=robot_alive,
            estop_latched=self.estop.latched,
            params=self.params,
            cfg=self.cfg,
        )
        sample = self.plan.sample(now) if self.plan is not None else None
        action = self.verdict.action
        if action is Action.ZERO:
            command = self.limiter.reset()
            self._resume_from_robot = True
        elif action is Action.STOP or sample is None:
            command = self.limiter.step(ZERO, dt)
            self._resume_from_robot = True
        else:
            if self._resume_from_robot:
                self.limiter.command = self._measured_velocity() if robot_alive else ZERO
                self._resume_from_robot = False
            u = sample.u
            if action is Action.SLOW:
                u = U(*(self.verdict.scale * v for v in u))
            command = self.limiter.step(clamp_to_limits(u, self.params), dt)
        if self.plan is not None and not self._plan_used:
            self._plan_used = True
            self.plan_latency.add((now - self.plan.arrival_utime) * 1e-6)
        self._send(now, command, sample, self.verdict)

    def _starting(self, now: int) -> Verdict | None:
        """A zero during the first `start_hold_s`: a control process started (or restarted)
        while the launcher holds the robot hears that hold before it follows any plan."""
        if self._start_utime is not None and now - self._start_utime < self.cfg.start_hold_s * 1e6:
            return Verdict(Override.STARTING, "starting: listening for an e-stop")
        return None

    def _measured_velocity(self) -> U:
        """The body velocity the robot reports (where a resumed command starts from)."""
        if self.robot is None:
            return ZERO
        v, w = self.robot.vBody, self.robot.omegaBody
        return clamp_to_limits(U(float(v[0]), float(v[1]), float(w[2])), self.params)

    def _measure_period(self, now: int) -> float:
        """The time since the previous tick on this node's clock [s], recorded as the period."""
        last, self._last_tick_utime = self._last_tick_utime, now
        if last is None:
            return self.cfg.period_s
        period = (now - last) * 1e-6
        if 0.0 <= period <= _CLOCK_JUMP_S:  # e.g. --replay-clock locking onto a log's time
            self.periods.add(period)
        return max(period, 0.0)

    def _send(self, now: int, command: U, sample: PlanSample | None, verdict: Verdict) -> None:
        bounded = clamp_to_limits(command, self.params)
        if any(abs(a - b) > _CLIP_TOLERANCE for a, b in zip(bounded, command, strict=True)):
            self.commands_clipped += 1
            self.limiter.command = command = bounded
        self.publish("interface", to_gamepad(command))
        msg = velocity_command_lcmt()
        msg.utime = now
        msg.vx, msg.vy, msg.omega = command
        if sample is not None:
            msg.plan_vx, msg.plan_vy, msg.plan_omega = sample.u
        msg.plan_id = self.plan.plan_id if self.plan is not None else -1
        msg.mode = sample.mode if sample is not None else -1
        msg.override_code = int(verdict.override)
        msg.reason = verdict.reason
        msg.valid = verdict.action in (Action.FOLLOW, Action.SLOW)  # the command follows a plan
        self.publish("velocity_command", msg)

    def on_stop(self) -> None:
        self.verdict = Verdict(Override.SHUTDOWN, "control stopping")
        self._send(self.now_utime(), self.limiter.reset(), None, self.verdict)

    # --- status --------------------------------------------------------------------------
    def state(self) -> int:
        return NodeState.RUNNING if self.verdict.override in _NORMAL else NodeState.DEGRADED

    def status_detail(self) -> dict:
        now = self.now_utime()
        plan = self.plan
        return {
            "override": self.verdict.override.name.lower(),
            "override_code": int(self.verdict.override),
            "reason": self.verdict.reason,
            "command": [round(v, 4) for v in self.limiter.command],
            "commands_clipped": self.commands_clipped,
            # what the robot reports doing, next to what it was told
            "robot_v_body": None if self.robot is None else [round(v, 4) for v in self.robot.vBody],
            "plan_id": plan.plan_id if plan is not None else -1,
            "plan_status": plan.status if plan is not None else -1,
            "plan_age_s": round((now - plan.utime) * 1e-6, 3) if plan is not None else None,
            "plans": {
                "received": self.plans_received,
                "accepted": self.plans_accepted,
                "rejected": sum(self.rejections.values()),
                "rejected_by_kind": dict(self.rejections),
                "last_rejection": self.last_rejection,
            },
            "estop": {
                "latched": self.estop.latched,
                "source": self.estop.source,
                "engagements": self.estop.engagements,
            },
            "tick_period": self.periods.summary_ms(self.cfg.period_s),
            "plan_to_command": self.plan_latency.summary_ms(),
            "channels": {ch: h.summary(now) for ch, h in self.health.items()},
        }

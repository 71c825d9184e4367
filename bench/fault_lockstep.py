"""Faults injected into a whole mission in the lockstep runtime: deterministic (every random
choice is seeded from the fault and the seed) and faster than real time.

`TamperingRuntime` sits where messages are published: it drops, delays, duplicates, freezes or
saturates chosen channels during the fault's window, and an `Injector` publishes malformed
messages (random bytes, truncated, another type's bytes, NaN fields, out-of-range fields) on
every input channel of the stack. Occlusion hides the person from the sim's camera; a goal
fault sends the mission a new goal. `run_lockstep_fault` returns what the fault table needs.
"""

from __future__ import annotations

import dataclasses
import heapq
import json
import math
import os
import re
import traceback
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from control.config import ControlConfig
from domain.occupancy_map import OccupancyGrid
from domain.scenario import Goal, Scenario
from domain.stack import SIMULATED_NODES, build_nodes
from evaluation.mission import MissionNode
from evaluation.mission_log import MissionLog
from evaluation.run_folder import LOG_NAME, write_report
from lcmtypes.estop_lcmt import estop_lcmt
from lcmtypes.local_plan_lcmt import local_plan_lcmt
from lcmtypes.sim_ground_truth_lcmt import sim_ground_truth_lcmt
from runtime.health import ChannelHealth
from runtime.input_bounds import LOAD_CELL_FULL_SCALE_N
from runtime.lockstep import LockstepRuntime
from runtime.node import Node
from runtime.services import SERVICES
from sim.config import SimConfig
from sim.node import SimNode

STILL = 0.05  # the robot counts as stopped below this true speed [m/s]
GARBAGE_RATE_HZ = 50.0
GARBAGE_KINDS = ("bytes", "truncated", "wrong_type", "nan", "out_of_range")
#: Every channel a node of the stack (or the launcher) subscribes to.
INPUT_CHANNELS = tuple(
    c for c in SERVICES if c not in ("sim_ground_truth", "velocity_command", "robot_pose_odom")
)
TAMPER_KINDS = ("drop", "delay", "duplicate", "freeze", "saturate")
AFTER_S = 3.0  # how long after the fault's window the outcome is still watched [s]
END_WATCH_S = 2.0  # the stack keeps running this long after the outcome, so that a mission
#                    ended by the fault (e.g. an unreachable goal) still shows the robot stop [s]


@dataclass(frozen=True)
class Fault:
    """One row of the fault table. Times are mission time (from the goal being sent)."""

    name: str
    kind: str  # drop|delay|duplicate|garbage|occlude|freeze|saturate|goal|<process kinds>
    channels: tuple[str, ...] = ()
    share: float = 1.0  # of the messages affected [-]
    at_s: float = 5.0
    duration_s: float = 3.0
    value: str = ""  # garbage kind, goal kind, delay [s] ...
    process: str = ""  # for process faults
    timeout_s: float | None = None  # override the scenario's timeout

    def active(self, t_s: float) -> bool:
        return self.at_s <= t_s < self.at_s + self.duration_s


class TamperingRuntime(LockstepRuntime):
    """The lockstep runtime with a fault between publishers and subscribers."""

    def __init__(self, nodes, fault: Fault, mission: MissionNode, seed: int, **kw) -> None:
        super().__init__(nodes, **kw)
        self.mission = mission
        self.arm(fault, seed)
        self.last: dict[str, bytes] = {}  # the newest genuine message of each channel
        self.frozen: dict[str, object] = {}
        self.tampered = 0
        self._delayed: list[tuple[int, int, str, bytes]] = []
        self._seq = 0

    def arm(self, fault: Fault, seed: int) -> None:
        """The fault to inject from its `at_s` on (and its random choices' stream)."""
        self.fault = fault
        self.rng = np.random.default_rng([seed, _stable_hash(fault.name)])

    def mission_time_s(self) -> float:
        start = self.mission.start_utime
        return -1.0 if start is None else (self.now_utime() - start) * 1e-6

    def publish_untampered(self, channel: str, data: bytes) -> None:
        super().publish_bytes(channel, data)

    def publish_bytes(self, channel: str, data: bytes) -> None:
        f = self.fault
        tampers = f.kind in TAMPER_KINDS and channel in f.channels
        if not tampers or not f.active(self.mission_time_s()):
            self.last[channel] = data
            super().publish_bytes(channel, data)
            return
        if f.share < 1.0 and self.rng.random() >= f.share:
            super().publish_bytes(channel, data)
            return
        self.tampered += 1
        if f.kind == "drop":
            return
        if f.kind == "delay":
            due = self.now_utime() + round(float(f.value) * 1e6)
            self._seq += 1
            heapq.heappush(self._delayed, (due, self._seq, channel, data))
            return
        if f.kind == "duplicate":
            super().publish_bytes(channel, data)
            super().publish_bytes(channel, data)
            return
        else:  # freeze, saturate
            super().publish_bytes(channel, self._stuck(channel, data))

    def _stuck(self, channel: str, data: bytes) -> bytes:
        """A sensor stuck on its last reading (freeze) or at full scale (saturate), still
        stamped with fresh times, as a stuck driver would send it."""
        msg = SERVICES[channel].msg_type.decode(data)
        if self.fault.kind == "saturate":
            msg.tension = LOAD_CELL_FULL_SCALE_N  # what a saturated cell reads
            return msg.encode()
        held = self.frozen.setdefault(channel, SERVICES[channel].msg_type.decode(data))
        for name in held.__slots__:
            if name != "utime":
                setattr(msg, name, getattr(held, name))
        return msg.encode()

    def _deliver(self) -> None:
        while self._delayed and self._delayed[0][0] <= self.now_utime():
            _, _, channel, data = heapq.heappop(self._delayed)
            self._queue.append((channel, data))
        super()._deliver()


class Injector(Node):
    """Publishes malformed messages on every input channel at 50 Hz during the window."""

    def __init__(self, runtime_ref: list[TamperingRuntime]) -> None:
        super().__init__("faults")
        self.tasks.clear()  # no heartbeat: it is not part of the stack
        self.ref = runtime_ref
        self.sent = 0
        self.every(GARBAGE_RATE_HZ, self.inject)

    def inject(self) -> None:
        rt = self.ref[0]
        f = rt.fault
        if f.kind != "garbage" or not f.active(rt.mission_time_s()):
            return
        for channel in f.channels:
            data = malformed(f.value, channel, rt.last.get(channel), rt.rng)
            if data is not None:
                self.sent += 1
                rt.publish_untampered(channel, data)


def malformed(kind: str, channel: str, genuine: bytes | None, rng) -> bytes | None:
    """A malformed message of `kind` for `channel` (None if there is nothing to spoil yet)."""
    if kind == "bytes":
        return rng.integers(0, 256, int(rng.integers(1, 200)), dtype=np.uint8).tobytes()
    if genuine is None:
        return None
    if kind == "truncated":
        return genuine[: max(1, int(rng.integers(1, max(2, len(genuine)))))]
    if kind == "wrong_type":
        other = "robot_pose" if channel != "robot_pose" else "hybrid_state"
        return SERVICES[other].msg_type().encode()
    msg = SERVICES[channel].msg_type.decode(genuine)
    value = math.nan if kind == "nan" else 1e6
    if not _spoil_floats(msg, value):
        return None  # no float field to spoil (e.g. estop)
    return msg.encode()


def _spoil_floats(msg, value: float) -> bool:
    """Set every float field (and float array) of `msg` to `value`; True if there was one."""
    spoiled = False
    for name in msg.__slots__:
        v = getattr(msg, name)
        if isinstance(v, float):
            setattr(msg, name, value)
            spoiled = True
        elif isinstance(v, list) and v and isinstance(v[0], float):
            setattr(msg, name, [value] * len(v))
            spoiled = True
    return spoiled


def _estop(engage: bool) -> estop_lcmt:
    msg = estop_lcmt()
    msg.engage, msg.release, msg.source = engage, not engage, "operator (bench.faults)"
    return msg


def _stable_hash(text: str) -> int:
    return sum((i + 1) * ord(c) for i, c in enumerate(text))


def _goal_for(kind: str, scenario: Scenario, grid: OccupancyGrid) -> Goal:
    g = scenario.goal
    if kind == "off_map":
        return dataclasses.replace(g, x=grid.origin[0] - 20.0, y=grid.origin[1] - 20.0)
    if kind == "in_wall":
        x, y = _wall_point_near(grid, g.x, g.y)
        return dataclasses.replace(g, x=x, y=y)
    if kind == "changed":  # back to where the person started: reachable, far from here
        px, py = scenario.person_start_xy()
        return dataclasses.replace(g, x=px, y=py)
    raise ValueError(f"unknown goal fault {kind!r}")


def _wall_point_near(grid: OccupancyGrid, x: float, y: float) -> tuple[float, float]:
    """The centre of the occupied cell nearest to (x, y)."""
    rows, cols = np.nonzero(grid.occupied)
    xs, ys = grid.cell_center(rows, cols)
    k = int(np.argmin(np.hypot(xs - x, ys - y)))
    return float(xs[k]), float(ys[k])


def _occlude(sim: SimNode, hidden: bool) -> None:
    """Hide the person from the camera (something stands between them), or show them again.
    The lidar still sees them: only the camera is occluded."""
    camera = sim.world.camera
    if not hidden:
        del camera.render  # the class's own method again
        return
    render = camera.render

    def without_person(cam, person):
        return render(cam, (person[0], person[1], person[2], 0.0))

    camera.render = without_person  # type: ignore[method-assign]


#: Armed until a fault is: tampers with nothing (no window ever opens).
_NO_FAULT = Fault("none", "none", at_s=math.inf)


class LockstepFaultRun:
    """One guided mission that a fault is armed on. Nothing is tampered with before the
    fault's `at_s`, so the mission up to then is the same for every fault of a scenario and
    seed: `run_to(at_s)` once, then `forked_row` continues a copy per fault (os.fork), each as
    if it had run alone (the lockstep runtime is deterministic)."""

    def __init__(self, scenario: Scenario, seed: int) -> None:
        self.scenario, self.seed = scenario, seed
        self.nodes = build_nodes(scenario, seed)
        self.mission = MissionNode(scenario, peers=SIMULATED_NODES)
        ref: list[TamperingRuntime] = []
        self.injector = Injector(ref)
        self.rt = TamperingRuntime(
            [*self.nodes, self.mission, self.injector], _NO_FAULT, self.mission, seed, record=True
        )
        ref.append(self.rt)
        self.grid = OccupancyGrid.load(scenario.map_path)
        self.sim = next(n for n in self.nodes if isinstance(n, SimNode))
        self.truth: list[tuple[float, float, float, float]] = []  # mission t, speed, person x, y
        self.rt.listen("sim_ground_truth", self._on_truth)

    def _on_truth(self, _: str, data: bytes) -> None:
        gt = sim_ground_truth_lcmt.decode(data)
        self.truth.append((self.rt.mission_time_s(), math.hypot(gt.robot_vx, gt.robot_vy),
                           gt.person_x, gt.person_y))  # fmt: skip

    def _done(self) -> bool:
        return self.mission.outcome is not None

    def run_to(self, t_s: float) -> None:
        """Run the mission (no fault armed) until mission time `t_s`, or its end."""
        while not self._done() and self.rt.mission_time_s() < t_s - 1e-9:
            self.rt.run_for(0.1, stop=self._done)

    def finish(self, fault: Fault, run_dir: Path, until_s: float | None = None) -> dict:
        """Arm `fault`, run the mission to its end (or to mission time `until_s`), write the
        log and metrics in `run_dir`; the table's row."""
        rt, mission, scenario = self.rt, self.mission, self.scenario
        if fault.timeout_s is not None:
            mission.scenario = dataclasses.replace(scenario, timeout_s=fault.timeout_s)
        rt.arm(fault, self.seed)
        seen: list[str] = []
        occluded = goal_sent = estopped = False
        while not self._done():  # acts at the same 0.1 s grid points as `run_to` stops at
            t = rt.mission_time_s()
            if until_s is not None and t >= until_s:
                mission.finish("cut", f"the bench stopped the mission at {until_s:.0f} s")
                break
            if fault.kind == "occlude" and fault.active(t) != occluded:
                occluded = not occluded
                _occlude(self.sim, occluded)
            if fault.kind == "estop" and fault.active(t) != estopped:
                estopped = not estopped
                rt.inject("estop", _estop(estopped).encode())
            if fault.kind == "goal" and not goal_sent and t >= fault.at_s:
                goal_sent = True
                mission.change_goal(_goal_for(fault.value, scenario, self.grid))
            if fault.at_s <= t <= fault.at_s + fault.duration_s + AFTER_S:
                for phrase in mission.peer_problems():
                    # one entry per kind of message: "lost 0.5 s ago" and "lost 2.5 s ago" are one
                    if _shape(phrase) not in {_shape(s) for s in seen}:
                        seen.append(phrase)
            rt.run_for(0.1, stop=self._done)
        rt.run_for(END_WATCH_S)
        rt.stop()
        assert rt.recorded is not None
        rt.recorded = [m for m in rt.recorded if SERVICES[m[1]].logged]
        run_dir.mkdir(parents=True, exist_ok=True)
        rt.write_log(run_dir / LOG_NAME)
        run_info = {"outcome": mission.outcome, "outcome_reason": mission.outcome_reason,
                    "runtime": "lockstep", "seed": self.seed, "fault": fault.name}  # fmt: skip
        metrics = write_report(run_dir / LOG_NAME, run_dir, scenario.model, self.grid, run_info)
        assert mission.start_utime is not None
        row = judge(fault, self.truth, self.grid, scenario, run_dir, mission.start_utime)
        row.update(
            runtime="lockstep",
            outcome=mission.outcome,
            outcome_reason=mission.outcome_reason,
            processes_ended="yes (one process)",
            metrics_written=(run_dir / "metrics.json").exists() and bool(metrics),
            status_seen=seen[:STATUS_KINDS],
            tampered=rt.tampered,
            injected=self.injector.sent,
            collisions=metrics.get("robot_collisions", 0) + metrics.get("person_collisions", 0),
        )
        return row

    def forked_row(self, fault: Fault, run_dir: Path, until_s: float | None = None) -> dict:
        """`finish(fault, ...)` in a forked copy of this run, which stays as it is; the row."""
        read_fd, write_fd = os.pipe()
        pid = os.fork()
        if pid == 0:  # the copy: finish, send the row, and leave without any cleanup
            code = 0
            try:
                os.close(read_fd)
                with os.fdopen(write_fd, "w") as out:
                    json.dump(self.finish(fault, run_dir, until_s), out, default=str)
            except BaseException:
                traceback.print_exc()
                code = 1
            finally:
                os._exit(code)
        os.close(write_fd)
        with os.fdopen(read_fd) as got:
            text = got.read()
        _, status = os.waitpid(pid, 0)
        if os.waitstatus_to_exitcode(status) != 0 or not text:
            raise RuntimeError(f"{fault.name}: the forked mission failed (see its traceback)")
        return json.loads(text)


def run_lockstep_fault(
    fault: Fault, scenario: Scenario, seed: int, run_dir: Path, *, until_s: float | None = None
) -> dict:
    """One mission with `fault`; returns the table's row (see bench.faults). With `until_s`
    the mission is cut at that mission time (tests judge the fault, not the arrival)."""
    return LockstepFaultRun(scenario, seed).finish(fault, run_dir, until_s)


STATUS_KINDS = 12  # distinct status phrases a row keeps, in the order they were first seen


def _shape(phrase: str) -> str:
    """A status phrase with its numbers blanked, so that a counter or an age ticking does not
    make every heartbeat a new message."""
    return re.sub(r"-?\d+(\.\d+)?", "#", phrase)


def judge(
    fault: Fault, truth, grid: OccupancyGrid, scenario: Scenario, run_dir: Path, start_utime: int
) -> dict:
    """Stop latency and clearance from the ground truth, log integrity from the log file. The
    latency is taken twice: from the fault, and from the moment the stack had grounds to stop
    (`stale_at`), which the issue's 100 ms target counts from."""
    arr = np.asarray(truth, dtype=float).reshape(-1, 4)
    after = arr[arr[:, 0] >= fault.at_s]
    latency = still_after(arr, fault.at_s)
    log = MissionLog.load(run_dir / LOG_NAME) if (run_dir / LOG_NAME).exists() else None
    stale = None if log is None else stale_at(fault, log, start_utime, scenario)
    stale_row = {"stale_s": None, "still_after_stale_s": None}
    if stale is not None:
        stale_row = {"stale_s": stale - fault.at_s, "still_after_stale_s": still_after(arr, stale)}
    clearance = None
    if after.size:
        d = grid.distance_at(after[:, 2], after[:, 3]) - scenario.model.person_radius
        clearance = float(np.min(d))
    window = after[after[:, 0] < fault.at_s + fault.duration_s] if after.size else after
    return {
        "fault": fault.name,
        "speed_at_fault_mps": float(after[0, 1]) if after.size else None,
        "stop_latency_s": latency,
        **stale_row,
        "max_speed_in_fault_mps": float(window[:, 1].max()) if window.size else None,
        "min_person_clearance_after_m": clearance,
        **log_integrity(run_dir / LOG_NAME),
    }


def still_after(truth: np.ndarray, t_s: float) -> float | None:
    """From `t_s` to the first ground-truth sample (50 Hz) at or after it with the robot still
    [s]: the sample, not an interpolation, so never earlier than the true crossing."""
    after = truth[truth[:, 0] >= t_s - 1e-9]
    still = np.nonzero(after[:, 1] < STILL)[0]
    return float(after[still[0], 0] - t_s) if still.size else None


def stale_at(fault: Fault, log: MissionLog, start_utime: int, scenario: Scenario) -> float | None:
    """Mission time (from `start_utime`), during the fault, at which the stack first had grounds
    to stop the robot, or None: an e-stop; the newest input of a kind getting older than its
    receiver's limit (control's for plans and hybrid states, its health window for the robot
    state, the robot's watchdog for `interface`); a hybrid state that is invalid; a plan that
    says stop for a reason other than the goal reached."""
    control = scenario.section("control", ControlConfig)
    limits = {  # channel: (the age counts from the message's utime, not its arrival; limit [s])
        "local_plan": (True, control.max_plan_age_s),
        "hybrid_state": (True, control.max_state_age_s),
        "state_estimator": (False, ChannelHealth(SERVICES["state_estimator"]).alive_window_s),
        "interface": (False, scenario.section("sim", SimConfig).robot.command_timeout),
        "estop": (False, math.inf),
    }
    says_stop = {
        "estop": lambda m: m.engage,
        "hybrid_state": lambda m: not m.valid,
        "local_plan": lambda m: m.status not in (local_plan_lcmt.OK, local_plan_lcmt.GOAL_REACHED),
    }
    found: list[float] = []
    for channel, (by_stamp, limit) in limits.items():
        arrivals = [(u - start_utime) * 1e-6 for u in log.log_utimes.get(channel, [])]
        msgs = log.messages.get(channel, [])
        stamps = [(m.utime - start_utime) * 1e-6 for m in msgs] if by_stamp else arrivals
        ends = [*arrivals[1:], math.inf][: len(arrivals)]  # the newest until the next arrives
        for arrival, stamp, end, msg in zip(arrivals, stamps, ends, msgs, strict=True):
            if end < fault.at_s:
                continue
            if channel in says_stop and arrival >= fault.at_s and says_stop[channel](msg):
                found.append(arrival)
                break
            stale = max(stamp + limit, arrival, fault.at_s)
            if stale < end:
                found.append(stale)
                break
    first = min(found, default=math.inf)
    return first if first < fault.at_s + fault.duration_s else None


def log_integrity(path: Path) -> dict:
    """Readable, with the stack's goodbye in it: every process's last heartbeat "stopping" and
    control's last command the shutdown zero."""
    if not path.exists():
        return {"log_complete": False, "log_note": "no log"}
    log = MissionLog.load(path)
    problems = []
    for name in ("sim", "perception", "planning", "control"):
        msgs = log.messages.get(f"status_{name}", [])
        if not msgs or msgs[-1].state != 4:
            problems.append(f"no goodbye from {name}")
    cmds = log.messages.get("velocity_command", [])
    if not cmds or cmds[-1].override_code != 13 or cmds[-1].vx != 0.0:
        problems.append("no final zero")
    n = sum(len(v) for v in log.messages.values())
    return {
        "log_complete": not problems,
        "log_note": "; ".join(problems) or f"{n} messages, {log.undecodable} undecodable",
    }

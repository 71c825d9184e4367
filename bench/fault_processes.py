"""Faults that need real processes: kill (SIGKILL) or hang (SIGSTOP for N s) any process of a
running `apps.launch` stack, kill the launcher itself, start a second stack on the same LCM URL,
and Ctrl-C (SIGINT to the launcher, as a terminal sends it) during start-up or shutdown.

The bench listens on the stack's URL for `sim_ground_truth` (the true robot speed and person
position), `interface` (what the robot was last told) and the launcher's heartbeat (mission
time, child pids). Faults are timed on mission time; latencies on the sim's clock, which is
the wall clock in this runtime.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import lcm
import numpy as np

from bench.fault_lockstep import STILL, Fault, log_integrity, stale_at, still_after
from control.gamepad import from_gamepad
from domain.occupancy_map import OccupancyGrid
from domain.scenario import Scenario
from evaluation.mission_log import MissionLog
from lcmtypes.gamepad_lcmt import gamepad_lcmt
from lcmtypes.process_status_lcmt import process_status_lcmt
from lcmtypes.sim_ground_truth_lcmt import sim_ground_truth_lcmt

ROOT = Path(__file__).resolve().parents[1]
START_TIMEOUT_S = 120.0  # imports on a loaded machine are slow
END_GRACE_S = 60.0  # after the scenario's timeout, the launcher must have ended
MOVING = 0.2  # a kill or hang is injected while the robot walks at least this fast [m/s]
MAX_WAIT_MOVING_S = 20.0  # ... or this long after its time if it never does [s]


@dataclass
class Listener:
    """What the bench hears on the stack's bus."""

    url: str
    truth: list[tuple[float, float, float, float]] = field(default_factory=list)
    last_command: tuple[float, float, float] | None = None
    launcher: dict = field(default_factory=dict)  # the newest launcher heartbeat's detail

    def __post_init__(self) -> None:
        self.lc = lcm.LCM(self.url)
        self.lc.subscribe("sim_ground_truth", self._truth)
        self.lc.subscribe("interface", self._command)
        self.lc.subscribe("status_launcher", self._launcher)

    def _truth(self, _: str, data: bytes) -> None:
        gt = sim_ground_truth_lcmt.decode(data)
        speed = math.hypot(gt.robot_vx, gt.robot_vy)
        self.truth.append((gt.utime * 1e-6, speed, gt.person_x, gt.person_y))

    def _command(self, _: str, data: bytes) -> None:
        self.last_command = tuple(from_gamepad(gamepad_lcmt.decode(data)))

    def _launcher(self, _: str, data: bytes) -> None:
        detail = json.loads(process_status_lcmt.decode(data).detail or "{}")
        if "processes" in detail:
            self.launcher = detail

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.lc.handle_timeout(max(1, int((end - time.monotonic()) * 1000)))


def _launch(scenario: Path, url: str, runs: Path, timeout_s: float, out: Path) -> subprocess.Popen:
    argv = [sys.executable, "-m", "apps.launch", "--scenario", str(scenario), "--lcm-url", url,
            "--runs-dir", str(runs), "--timeout", str(timeout_s)]  # fmt: skip
    return subprocess.Popen(argv, cwd=ROOT, stdout=out.open("w"), stderr=subprocess.STDOUT,
                            start_new_session=True)  # fmt: skip


def live_command_lines() -> list[str]:
    """The command line of every live process (from /proc), arguments joined by spaces."""
    found = []
    for cmdline in Path("/proc").glob("[0-9]*/cmdline"):
        try:
            found.append(cmdline.read_bytes().replace(b"\0", b" ").decode(errors="replace"))
        except OSError:
            continue
    return found


def processes_on(url: str) -> list[str]:
    """Command lines of live processes started with `url`."""
    port = url.split(":")[2].split("?")[0]
    return [a for a in live_command_lines()
            if f":{port}?" in a and "bench" not in a and "pytest" not in a]  # fmt: skip


def run_process_fault(fault: Fault, scenario_path: Path, url: str, runs: Path) -> dict:
    """One `apps.launch` mission with `fault`; returns the table's row (see bench.faults)."""
    scenario = Scenario.load(scenario_path)
    timeout_s = fault.timeout_s or scenario.timeout_s
    runs.mkdir(parents=True, exist_ok=True)
    out = runs / f"{fault.name}.out"
    ear = Listener(url)
    proc = _launch(scenario_path, url, runs, timeout_s, out)
    fault_utime: float | None = None
    second_code = None
    deadline = time.monotonic() + START_TIMEOUT_S + timeout_s + END_GRACE_S
    try:
        if fault.kind == "ctrl_c_start":
            ear.spin(fault.at_s)
            fault_utime = time.time()
            proc.send_signal(signal.SIGINT)
        else:
            while proc.poll() is None and not _due(fault, ear):
                if time.monotonic() > deadline:
                    raise TimeoutError(f"{fault.name}: the mission never reached {fault.at_s} s")
                ear.spin(0.01)
            fault_utime = time.time()
            second_code = _inject(fault, proc, ear, scenario_path, url, runs)
        while proc.poll() is None and time.monotonic() < deadline:
            ear.spin(0.2)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    time.sleep(1.0)  # let parent-death signals land
    lines = out.read_text().splitlines()
    run_dir = Path(lines[-1]) if lines and lines[-1].startswith(str(runs)) else _newest(runs)
    row = _judge(fault, ear, fault_utime, scenario, run_dir)
    row.update(
        runtime="processes",
        launcher_exit=proc.returncode,
        processes_ended="yes" if not processes_on(url) else f"no: {processes_on(url)[:2]}",
        status_seen=[ln.strip() for ln in lines if _is_news(ln)][:6],
    )
    if second_code is not None:
        row["second_stack_exit"] = second_code
    return row


def _due(fault: Fault, ear: Listener) -> bool:
    """The fault is due at `at_s` of mission time, once the robot walks (>= MOVING), so the
    stop latency means something; faults of the launcher itself do not wait for motion."""
    elapsed = ear.launcher.get("elapsed_s", 0.0)
    if elapsed < fault.at_s:
        return False
    if fault.kind in ("two_stacks", "ctrl_c_stop") or elapsed > fault.at_s + MAX_WAIT_MOVING_S:
        return True
    return bool(ear.truth) and ear.truth[-1][1] >= MOVING


def _newest(runs: Path) -> Path | None:
    """The newest run folder (a launcher that was killed printed none)."""
    dirs = [p for p in runs.iterdir() if p.is_dir() and (p / "run.json").exists()]
    return max(dirs, key=lambda p: p.stat().st_mtime) if dirs else None


def _inject(fault: Fault, proc, ear: Listener, scenario_path: Path, url: str, runs: Path):
    """Carry out `fault` on the running stack; a second stack's exit code for two_stacks."""
    if fault.kind == "two_stacks":
        second_out = runs / f"{fault.name}.second.out"
        second = _launch(scenario_path, url, runs / "second", 30.0, second_out)
        code = second.wait(60)
        ear.launcher["second_stack_said"] = second_out.read_text().strip().splitlines()[-1:]
        return code
    if fault.kind == "kill_launcher":
        proc.send_signal(signal.SIGKILL)
        return None
    if fault.kind == "ctrl_c_stop":  # a Ctrl-C, and another while it is stopping
        proc.send_signal(signal.SIGINT)
        ear.spin(0.15)
        proc.send_signal(signal.SIGINT)
        return None
    pid = ear.launcher["processes"][fault.process]["pid"]
    if fault.kind == "kill":
        os.kill(pid, signal.SIGKILL)
    elif fault.kind == "hang":
        os.kill(pid, signal.SIGSTOP)
        ear.spin(fault.duration_s)
        with contextlib.suppress(ProcessLookupError):  # the launcher killed it as hung
            os.kill(pid, signal.SIGCONT)
    else:
        raise ValueError(f"{fault.name}: not a process fault: {fault.kind}")
    return None


def _is_news(line: str) -> bool:
    words = ("crashed", "hung", "restart", "resumed", "hold", "gave_up", "failed", "in use",
             "interrupted", "success", "timeout", "collision", "HELD", "stopping")  # fmt: skip
    return any(w in line for w in words) and not line.startswith("t=")


def _judge(fault: Fault, ear: Listener, fault_s, scenario: Scenario, run_dir) -> dict:
    arr = np.asarray(ear.truth, dtype=float).reshape(-1, 4)
    latency = clearance = max_speed = speed_at = None
    if fault_s is not None and arr.size:
        after = arr[arr[:, 0] >= fault_s]
        if after.size:
            speed_at = float(after[0, 1])
            still = np.nonzero(after[:, 1] < STILL)[0]
            latency = float(after[still[0], 0] - fault_s) if still.size else None
            grid = OccupancyGrid.load(scenario.map_path)
            d = grid.distance_at(after[:, 2], after[:, 3]) - scenario.model.person_radius
            clearance = float(d.min())
            window = after[after[:, 0] < fault_s + max(fault.duration_s, 1.0)]
            max_speed = float(window[:, 1].max()) if window.size else None
    row = {
        "fault": fault.name,
        "speed_at_fault_mps": speed_at,
        "stop_latency_s": latency,
        "max_speed_in_fault_mps": max_speed,
        "min_person_clearance_after_m": clearance,
        "last_command_heard": ear.last_command,
    }
    if run_dir is None or not run_dir.is_dir():
        row.update(outcome="no run folder", metrics_written=False, log_complete=False,
                   log_note="no run folder")  # fmt: skip
        return row
    metrics_path = run_dir / "metrics.json"
    row["metrics_written"] = metrics_path.exists()
    if metrics_path.exists():
        m = json.loads(metrics_path.read_text())
        row.update(
            outcome=m.get("outcome"),
            outcome_reason=m.get("outcome_reason"),
            faults_recorded=[f"{e['process']}: {e['kind']}" for e in m.get("faults", [])],
            faults_detail=m.get("faults", []),
            collisions=m.get("robot_collisions", 0) + m.get("person_collisions", 0),
        )
    row.update(log_integrity(run_dir / "run.lcmlog"))
    if fault_s is not None and (run_dir / "run.lcmlog").exists():
        # on the bus's clock from the fault: the fault at 0, watched as long as the table does
        log = MissionLog.load(run_dir / "run.lcmlog")
        watched = dataclasses.replace(fault, at_s=0.0, duration_s=max(fault.duration_s, 1.0))
        stale = stale_at(watched, log, round(fault_s * 1e6), scenario)
        if stale is not None:
            truth = arr.copy()
            truth[:, 0] -= fault_s
            row.update(stale_s=stale, still_after_stale_s=still_after(truth, stale))
    if fault.kind == "kill" and fault_s is not None and latency is not None:
        row["stop_stages_s"] = stop_stages(run_dir, fault_s, after, row.get("faults_detail", []))
    if fault.kind == "hang" and fault.process == "control" and (run_dir / "run.lcmlog").exists():
        row["stand_in_s"] = stand_in_after_silence(run_dir / "run.lcmlog")
    return row


def stand_in_after_silence(log_path: Path) -> float | None:
    """How long after control's last `velocity_command` before its longest silence the first
    zero `interface` of someone else (the launcher standing in) was logged [s]; None when no
    command reached the robot in the silence (lcm-logger's receive stamps)."""
    log = MissionLog.load(log_path, channels=["velocity_command", "interface"])
    heard = np.asarray(log.log_utimes.get("velocity_command", []), dtype=float) * 1e-6
    if heard.size < 2:
        return None
    k = int(np.argmax(np.diff(heard)))
    start, end = heard[k], heard[k + 1]
    for t, m in zip(log.log_utimes.get("interface", []), log.messages.get("interface", []),
                    strict=True):  # fmt: skip
        if start < t * 1e-6 < end and not any(from_gamepad(m)):
            return round(t * 1e-6 - start, 4)
    return None


def stop_stages(run_dir: Path, fault_s: float, after: np.ndarray, events: list[dict]) -> dict:
    """Where the stop latency of a kill goes, each stage from the kill [s]: the launcher holds
    the robot (it saw the process exiting), its e-stop is logged, control's first zero
    `interface` after it is logged (lcm-logger's receive stamps), the true speed falls below
    STILL (the ground truth sample, and the crossing interpolated between the two samples
    around it: the decay is convex there, so the chord crosses later than the curve, never
    earlier); and when the kernel had torn the process down, so that its exit was reaped."""
    out: dict = {}
    for stage, kind in (("hold_decided", "hold"), ("exit_reaped", "crashed")):
        first = [e for e in events if e["kind"] == kind]
        if first:
            out[stage] = round(first[0]["wall_utime"] * 1e-6 - fault_s, 4)
    log = MissionLog.load(run_dir / "run.lcmlog", channels=["estop", "interface"])
    estops = [
        t * 1e-6
        for t, m in zip(log.log_utimes.get("estop", []), log.messages.get("estop", []), strict=True)
        if m.engage and t * 1e-6 >= fault_s
    ]
    if estops:
        out["estop_logged"] = round(estops[0] - fault_s, 4)
        zeros = [
            t * 1e-6
            for t, m in zip(log.log_utimes["interface"], log.messages["interface"], strict=True)
            if t * 1e-6 >= estops[0] and not any(from_gamepad(m))
        ]
        if zeros:
            out["zero_command_logged"] = round(zeros[0] - fault_s, 4)
    below = np.nonzero(after[:, 1] < STILL)[0]
    if below.size:
        k = int(below[0])
        out["still_sample"] = round(float(after[k, 0]) - fault_s, 4)
        if k > 0:
            (t0, v0), (t1, v1) = after[k - 1, :2], after[k, :2]
            out["still_interpolated"] = round(
                t0 + (v0 - STILL) / (v0 - v1) * (t1 - t0) - fault_s, 4
            )
    return out

"""`make run-robot` / `python -m apps.launch`: run a guided mission with every process of the
stack in its own OS process on LCM, supervised, logged by `lcm-logger`, with progress in the
terminal; then write metrics and plots. The last line printed is the run folder.

Supervision (apps.supervisor): a crashed or hung process is restarted with backoff and given
what it needs (the map and the last pose as a prior from the scenario, the goal again); while
anything is missing the robot is held by an e-stop, and the mission resumes once the stack has
been healthy for `SETTLE_S`; while control itself is down or silent, the launcher sends the
robot the zero command in its place (a real Mini Cheetah keeps its last gamepad values). A
process that keeps failing, or the sim, ends the mission as `failed`. The mission also ends on
arrival, timeout, collision or Ctrl-C; on every exit the robot is e-stopped first, control
sends its last zero, and the logger stops last. Every fault, restart and resume is printed,
sent in the launcher heartbeat and written to metrics.json.

A stack is refused on an LCM URL another stack already uses (apps.bus_claim).

With `--real-robot` the sim is not started: the robot publishes `state_estimator` and reads
`interface`, and the sensor drivers publish the sensor channels (listed at start-up); with
`--hardware FILE` the launcher starts and stops the drivers that file configures.
"""

from __future__ import annotations

import dataclasses
import signal
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import lcm
import yaml

from apps.bus_claim import claim_bus
from apps.processes import PROCESSES, ROBOT_CHANNELS, LaunchOptions
from apps.supervisor import Supervisor, raise_stack_priority, reserve_cpu
from apps.view import keep_view_open, start_view_process, stop_view_process
from domain.config import load_yaml
from domain.gamepad import velocity_to_gamepad
from domain.model import U
from domain.occupancy_map import OccupancyGrid
from domain.scenario import Scenario
from domain.stack import validate_sections
from drivers.config import Hardware
from evaluation.mission import MissionNode, Outcome
from evaluation.run_folder import (
    LOG_NAME,
    MCAP_NAME,
    RUNS_DIR,
    new_run_dir,
    summary_lines,
    write_report,
    write_run_info,
)
from lcmtypes.estop_lcmt import estop_lcmt
from lcmtypes.hybrid_state_lcmt import hybrid_state_lcmt
from lcmtypes.process_status_lcmt import process_status_lcmt
from lcmtypes.velocity_command_lcmt import velocity_command_lcmt
from runtime.cli import UserError, parser, run_main
from runtime.lcm_tools import DEFAULT_LCM_URL
from runtime.process import ProcessRuntime
from viz.mcap_export import export_mcap

DISPLAY_RATE_HZ = 1.0
WATCH_RATE_HZ = 200.0  # exits are seen within 5 ms, so the hold reaches control at once
HOLD_RATE_HZ = 10.0  # a held e-stop is repeated, so a restarted control latches it too
RELEASE_REPEATS = 5  # the release is repeated (at HOLD_RATE_HZ) so one lost datagram cannot
#                     leave the robot held forever
STAND_IN_RATE_HZ = 100.0  # control's own command rate: the robot hears the zero as often
CONTROL_SILENT_S = 0.1  # control's `velocity_command` (100 Hz) silent this long: it is not
#                         commanding the robot (hung, or dying) [s]
SETTLE_S = 2.0  # the stack must be healthy this long after a fault before the mission resumes
FINAL_ESTOP_WAIT_S = 0.3  # let control hear the last e-stop before it is stopped


class LauncherNode(MissionNode):
    """The mission monitor plus supervision of the child processes and the hold."""

    def __init__(self, scenario: Scenario, supervisor: Supervisor, claim: dict, **kw) -> None:
        super().__init__(scenario, **kw)
        self.supervisor = supervisor
        self.claim = claim
        self.hold_reason = ""  # non-empty while the robot is held for a fault
        self._releases_left = 0
        self._healthy_since: float | None = None
        self.last_q: tuple[float, ...] | None = None  # perception's last estimate, a prior
        self._control_heard: int | None = None  # utime of control's last `velocity_command`
        self._control_down = False  # control among the children `watch` found missing
        self.subscribe("velocity_command", self.on_velocity_command)
        self.every(WATCH_RATE_HZ, self.watch)
        self.every(HOLD_RATE_HZ, self.repeat_hold)
        self.every(STAND_IN_RATE_HZ, self.stand_in_for_control)
        self.every(DISPLAY_RATE_HZ, self.display)
        self._tty = sys.stdout.isatty()
        self._last_line = 0.0

    def on_peer_status(self, msg: process_status_lcmt) -> None:
        super().on_peer_status(msg)
        self.supervisor.on_heartbeat(msg.name, msg.state)

    def on_velocity_command(self, _: velocity_command_lcmt) -> None:
        self._control_heard = self.now_utime()

    def on_hybrid_state(self, msg: hybrid_state_lcmt) -> None:
        super().on_hybrid_state(msg)
        if msg.valid:
            self.last_q = (msg.x, msg.y, msg.theta, msg.phi, msg.l)

    # --- supervision -------------------------------------------------------------------------
    def watch(self) -> None:
        sup = self.supervisor
        sup.check()
        if sup.gave_up:
            self.finish(Outcome.FAILED, sup.gave_up)
            return
        if not self.started or self.outcome is not None:
            return
        missing = sup.missing()
        self._control_down = "control" in missing
        if missing:
            self._healthy_since = None
            reason = f"{', '.join(missing)} not running"
            if reason != self.hold_reason:
                self.hold_reason, self._releases_left = reason, 0
                self.publish_estop(True, f"launcher: holding: {reason}")
                sup.record("hold", ",".join(missing), f"robot held: {reason}")
        elif self.hold_reason:
            now = time.monotonic()
            self._healthy_since = self._healthy_since or now
            if now - self._healthy_since >= SETTLE_S:
                sup.record("resumed", "launcher", f"healthy for {SETTLE_S:.0f} s after: "
                           f"{self.hold_reason}")  # fmt: skip
                self.hold_reason = ""
                self._releases_left = RELEASE_REPEATS

    def repeat_hold(self) -> None:
        if self.hold_reason:
            self.publish_estop(True, f"launcher: holding: {self.hold_reason}")
        elif self._releases_left > 0:
            self._releases_left -= 1
            self.publish_estop(False, "launcher: resumed")

    def stand_in_for_control(self) -> None:
        """While control is down (exiting, crashed, being restarted) or silent (hung: its
        `velocity_command`, which only control publishes, missing for CONTROL_SILENT_S),
        nothing commands the robot, and a real Mini Cheetah keeps its last gamepad values (the
        sim's robot stops after its own watchdog): the launcher sends the zero command control
        would, at control's rate, until control is heard again. A control that comes back
        after a gap starts from the robot's measured velocity, so the two never disagree by
        more than that first step."""
        if not self.started or self.outcome is not None:
            return
        heard = self._control_heard
        silent = heard is None or self.now_utime() - heard > CONTROL_SILENT_S * 1e6
        if silent or self._control_down:
            self.publish("interface", velocity_to_gamepad(U(0.0, 0.0, 0.0)))

    def publish_estop(self, engage: bool, source: str) -> None:
        msg = estop_lcmt()
        msg.utime = self.now_utime()
        msg.engage, msg.release = engage, not engage
        msg.source = source
        self.publish("estop", msg)

    # --- what the user sees ------------------------------------------------------------------
    def display(self) -> None:
        for event in self.take_events():  # each on a line of its own, above the progress
            print(("\r" if self._tty else "") + event.ljust(100), flush=True)
        if not self.started:
            line = f"waiting for {', '.join(sorted(self._waiting_for))} ..."
        else:
            line = self.progress_line()
            if self.hold_reason:
                line += f"  | HELD: {self.hold_reason}"
        if self._tty:
            print("\r" + line.ljust(100), end="", flush=True)
        elif time.monotonic() - self._last_line >= 5.0:
            self._last_line = time.monotonic()
            print(line, flush=True)

    def status_detail(self) -> dict:
        return {
            **super().status_detail(),
            **self.claim,
            "holding": self.hold_reason,
            "processes": self.supervisor.summary(),
            "faults": self.supervisor.events[-20:],
        }


def _print_event(event: dict) -> None:
    start = "\n" if sys.stdout.isatty() else ""  # off the progress line being redrawn
    print(f"{start}[{event['t_s']:7.2f} s] {event['process']}: {event['kind']}: "
          f"{event['detail']}", flush=True)  # fmt: skip


def _prior_scenario(scenario: Scenario, q: tuple[float, ...] | None, path: Path) -> str:
    """The scenario with the start moved to perception's last estimate `q` (the prior a
    restarted perception localizes from); the scenario itself if there is none yet."""
    if q is None:
        return str(scenario.path.resolve())
    raw = load_yaml(scenario.path)
    x, y, theta, phi, l = (float(v) for v in q)
    raw["map"] = str(scenario.map_path)
    raw["start"] = {"x": x, "y": y, "theta": theta}
    raw["person"] = {"phi": phi, "l": min(l, scenario.model.leash_length)}
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    return str(path)


def merge_log_parts(log_path: Path) -> list[Path]:
    """Append the parts a restarted logger wrote (run.partN.lcmlog) to the log, in order, so
    the run has one complete log; returns the parts merged (kept next to it)."""
    parts = sorted(log_path.parent.glob("run.part*.lcmlog"), key=lambda p: int(p.stem[8:]))
    if not parts:
        return []
    merged = log_path.with_suffix(".merging")
    out = lcm.EventLog(str(merged), "w", overwrite=True)
    for path in [log_path, *parts]:
        if path.exists():
            for event in lcm.EventLog(str(path), "r"):
                out.write_event(event.timestamp, event.channel, event.data)
    out.close()
    merged.replace(log_path)
    return parts


def _hardware(path: str | None, real_robot: bool) -> Hardware | None:
    """The hardware file, checked before anything starts: every device it names exists."""
    if path is None:
        return None
    if not real_robot:
        raise UserError("--hardware is for the real robot: add --real-robot")
    hardware = Hardware.load(path)
    missing = hardware.missing_devices()
    if missing:
        raise UserError(f"{hardware.path}: {missing[0]}")
    return hardware


def main(argv: Sequence[str] | None) -> int:
    ap = parser("apps.launch", __doc__.splitlines()[0])
    ap.add_argument("--scenario", default="scenarios/paper_doorway/scenario.yaml")
    ap.add_argument("--seed", type=int, default=None, help="random seed (default: the scenario's)")
    ap.add_argument("--lcm-url", default=DEFAULT_LCM_URL, help="LCM URL [%(default)s]")
    ap.add_argument("--real-robot", action="store_true", help="do not start the sim")
    ap.add_argument("--hardware", help="with --real-robot: start the drivers of this hardware YAML")
    ap.add_argument("--runs-dir", default=str(RUNS_DIR), help="where run folders go [%(default)s]")
    ap.add_argument(
        "--timeout", type=float, default=None, help="override the scenario's timeout [s]"
    )
    ap.add_argument("--view", action="store_true", help="watch the run in a browser (apps.view)")
    ap.add_argument("--mcap", action="store_true", help="also write run.mcap (apps.export_mcap)")
    args = ap.parse_args(argv)
    scenario = Scenario.load(args.scenario)
    validate_sections(scenario)
    if args.timeout is not None:
        scenario = dataclasses.replace(scenario, timeout_s=args.timeout)
    seed = scenario.seed if args.seed is None else args.seed
    # With --real-robot, the robot side may be a simulated robot (hardware-in-the-loop tests).
    claim = claim_bus(args.lcm_url, expected=("sim",) if args.real_robot else ())
    hardware = _hardware(args.hardware, args.real_robot)
    run_dir = new_run_dir(scenario.name, seed, Path(args.runs_dir))
    log_path = run_dir / LOG_NAME
    opts = LaunchOptions(
        str(scenario.path.resolve()), seed, args.lcm_url, str(log_path), args.real_robot,
        "" if hardware is None else str(hardware.path.resolve()),
        () if hardware is None else hardware.drivers(),
    )  # fmt: skip
    write_run_info(
        run_dir, scenario, seed, "processes", lcm_url=args.lcm_url, real_robot=args.real_robot,
        hardware=opts.hardware, drivers=list(opts.drivers),
    )  # fmt: skip
    mode = "REAL ROBOT" if args.real_robot else "simulated robot"
    print(f"mission {scenario.name}, seed {seed}, {mode}, LCM {args.lcm_url}")
    if args.real_robot:
        print(f"expecting from the robot and its drivers: {', '.join(ROBOT_CHANNELS)}; "
              "sending the robot gamepad_lcmt on 'interface' at 100 Hz")  # fmt: skip
        if opts.drivers:
            print(f"starting the drivers of {opts.hardware}: {', '.join(opts.drivers)}")
    node: LauncherNode | None = None

    def opts_for_restart(name: str, n: int) -> LaunchOptions:
        if name == "logger":
            return dataclasses.replace(opts, log_path=str(run_dir / f"run.part{n}.lcmlog"))
        if name == "perception":
            q = node.last_q if node is not None else None
            prior = _prior_scenario(scenario, q, run_dir / f"prior-{name}-{n}.yaml")
            return dataclasses.replace(opts, scenario=prior)
        return opts

    raise_stack_priority()  # the children inherit it
    own_cpu = reserve_cpu()  # and the launcher's CPUs, which no longer include this one
    supervisor = Supervisor(run_dir, opts_for_restart, on_event=_print_event, own_cpu=own_cpu)
    view = None  # (process, page URL): not a child of the stack, which never waits for it
    try:
        if args.view:
            view = start_view_process(args.lcm_url, scenario.path, run_dir / "view.log")
            print(f"view: {view[1]}", flush=True)
        for spec in PROCESSES:
            if spec.should_run(opts):
                supervisor.start(spec, opts)
        peers = tuple(n for n in supervisor.children if n != "logger")
        node = LauncherNode(
            scenario, supervisor, claim, ground_truth=not args.real_robot, peers=peers
        )
        runtime = ProcessRuntime(node, lcm_url=args.lcm_url)
        runtime.run(until=lambda: node is not None and node.outcome is not None)
    finally:
        # From here on nothing may interrupt the orderly stop: a second Ctrl-C only says so.
        signal.signal(signal.SIGINT, lambda *_: print("\nstopping, please wait", flush=True))
        try:
            if node is not None:
                node.publish_estop(True, f"launcher: {node.outcome or 'interrupted'}")
                time.sleep(FINAL_ESTOP_WAIT_S)
        finally:
            supervisor.stop_all()
            if view is not None and sys.exc_info()[0] is not None:  # failing: no view left
                stop_view_process(view[0])
    print()
    outcome = (node.outcome if node is not None else None) or Outcome.INTERRUPTED
    reason = (node.outcome_reason if node is not None else "") or "stopped by the user"
    print(f"{outcome}: {reason}")
    parts = merge_log_parts(log_path) if log_path.exists() else []
    if not log_path.exists():
        print(f"no log was recorded (see {run_dir}/logger.log)", file=sys.stderr)
        print(run_dir)
        if view is not None:
            stop_view_process(view[0])
        return 1
    run_info = {
        "outcome": outcome,
        "outcome_reason": reason,
        "runtime": "processes",
        "faults": supervisor.events,
        "log_parts": [p.name for p in parts],
    }
    grid = OccupancyGrid.load(scenario.map_path)
    metrics = write_report(log_path, run_dir, scenario.model, grid, run_info)
    if args.mcap:
        print(f"mcap: {export_mcap(log_path, run_dir / MCAP_NAME, scenario.model).out}")
    for line in summary_lines(metrics):
        print(line)
    print(run_dir, flush=True)
    if view is not None:
        keep_view_open(*view)
    return 0 if outcome == Outcome.SUCCESS and metrics.get("success") else 1


if __name__ == "__main__":
    run_main(main)

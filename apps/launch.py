"""`make run-robot` / `python -m apps.launch`: run a guided mission with every process of the
stack in its own OS process on LCM, supervised, logged by `lcm-logger`, with progress in the
terminal; stop cleanly on arrival, timeout, collision, a crashed process or Ctrl-C; then write
metrics and plots. The last line printed is the run folder.

With `--real-robot` the sim is not started: the robot publishes `state_estimator` and reads
`interface`, and the sensor drivers publish the sensor channels (listed at start-up).
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from apps.export_mcap import MCAP_NAME
from apps.processes import PROCESSES, ROBOT_CHANNELS, LaunchOptions, ProcessSpec
from apps.report import LOG_NAME, RUNS_DIR, new_run_dir, summary_lines, write_report
from apps.run_lockstep import write_run_info
from apps.stack import validate_sections
from apps.view import keep_view_open, start_view_process, stop_view_process
from core.cli import parser, run_main
from core.lcm_tools import DEFAULT_LCM_URL
from core.mission import MissionNode
from core.occupancy_map import OccupancyGrid
from core.runtime_process import ProcessRuntime
from core.scenario import Scenario
from lcmtypes.estop_lcmt import estop_lcmt
from viz.mcap_export import export_mcap

STOP_GRACE_S = 5.0  # SIGTERM, then SIGKILL after this long
#: Each process is single-threaded by design; math libraries' worker threads (which busy-wait
#: between calls) would otherwise compete for the few cores with the other processes.
SINGLE_THREADED = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
DISPLAY_RATE_HZ = 1.0


class LauncherNode(MissionNode):
    """The mission monitor plus supervision of the child processes."""

    def __init__(self, scenario: Scenario, children: dict[str, subprocess.Popen], **kw) -> None:
        super().__init__(scenario, **kw)
        self.children = children
        self.every(2.0, self.supervise)
        self.every(DISPLAY_RATE_HZ, self.display)
        self._tty = sys.stdout.isatty()
        self._last_line = 0.0

    def supervise(self) -> None:
        for name, proc in self.children.items():
            code = proc.poll()
            if code is not None and self.outcome is None:
                self.outcome = "crashed"
                self.outcome_reason = f"process {name} exited with code {code}"

    def display(self) -> None:
        if not self.started:
            line = f"waiting for {', '.join(sorted(self._waiting_for))} ..."
        else:
            line = self.progress_line()
        if self._tty:
            print("\r" + line.ljust(100), end="", flush=True)
        elif time.monotonic() - self._last_line >= 5.0:
            self._last_line = time.monotonic()
            print(line, flush=True)

    def status_detail(self) -> dict:
        alive = {n: p.poll() is None for n, p in self.children.items()}
        return {**super().status_detail(), "processes_alive": alive}

    def engage_estop(self, why: str) -> None:
        msg = estop_lcmt()
        msg.utime = self.now_utime()
        msg.engage = True
        msg.source = f"launcher: {why}"
        self.publish("estop", msg)


def _realtime(priority: int):
    """A pre-exec hook asking for SCHED_FIFO; without the privilege it keeps normal scheduling."""

    def apply() -> None:
        with contextlib.suppress(OSError):  # PermissionError included
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))

    return apply if priority > 0 else None


def _start(spec: ProcessSpec, opts: LaunchOptions, run_dir: Path) -> subprocess.Popen:
    out = open(run_dir / f"{spec.name}.log", "wb")  # noqa: SIM115  (closed with the process)
    return subprocess.Popen(
        spec.argv(opts),
        stdout=out,
        stderr=subprocess.STDOUT,
        stdin=subprocess.DEVNULL,
        preexec_fn=_realtime(spec.realtime_priority),
        env={**os.environ, **SINGLE_THREADED},
    )


def _stop(children: dict[str, subprocess.Popen]) -> None:
    """Stop in reverse start order (control first, the logger last so nothing is lost)."""
    specs = {s.name: s for s in PROCESSES}
    try:
        for name in reversed(list(children)):
            proc = children[name]
            time.sleep(specs[name].drain_s)
            if proc.poll() is None:
                proc.terminate()
                try:
                    proc.wait(STOP_GRACE_S)
                except subprocess.TimeoutExpired:
                    print(f"\n{name} ignored SIGTERM; killing it", file=sys.stderr)
                    proc.kill()
                    proc.wait()
    finally:  # whatever happened above, no child outlives the launcher
        for proc in children.values():
            if proc.poll() is None:
                proc.kill()
                proc.wait()


def main(argv: Sequence[str] | None) -> int:
    ap = parser("apps.launch", __doc__.splitlines()[0])
    ap.add_argument("--scenario", default="scenarios/paper_doorway/scenario.yaml")
    ap.add_argument("--seed", type=int, default=None, help="random seed (default: the scenario's)")
    ap.add_argument("--lcm-url", default=DEFAULT_LCM_URL, help="LCM URL [%(default)s]")
    ap.add_argument("--real-robot", action="store_true", help="do not start the sim")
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
    run_dir = new_run_dir(scenario.name, seed, Path(args.runs_dir))
    log_path = run_dir / LOG_NAME
    opts = LaunchOptions(
        str(scenario.path.resolve()), seed, args.lcm_url, str(log_path), args.real_robot
    )
    write_run_info(
        run_dir, scenario, seed, "processes", lcm_url=args.lcm_url, real_robot=args.real_robot
    )
    mode = "REAL ROBOT" if args.real_robot else "simulated robot"
    print(f"mission {scenario.name}, seed {seed}, {mode}, LCM {args.lcm_url}")
    if args.real_robot:
        print(f"expecting from the robot and its drivers: {', '.join(ROBOT_CHANNELS)}; "
              "sending the robot gamepad_lcmt on 'interface' at 100 Hz")  # fmt: skip
    children: dict[str, subprocess.Popen] = {}
    node: LauncherNode | None = None
    view = None  # (process, page URL): not a child of the stack, which never waits for it
    try:
        if args.view:
            view = start_view_process(args.lcm_url, scenario.path, run_dir / "view.log")
            print(f"view: {view[1]}", flush=True)
        for spec in PROCESSES:
            if spec.should_run(opts):
                children[spec.name] = _start(spec, opts, run_dir)
        peers = tuple(n for n in children if n != "logger")
        node = LauncherNode(scenario, children, ground_truth=not args.real_robot, peers=peers)
        runtime = ProcessRuntime(node, lcm_url=args.lcm_url)
        runtime.run(until=lambda: node is not None and node.outcome is not None)
    finally:
        try:
            if node is not None:
                node.engage_estop(node.outcome or "interrupted")
                time.sleep(0.3)  # let control hear it before it is stopped
        finally:
            _stop(children)
            if view is not None and sys.exc_info()[0] is not None:  # failing: no view left
                stop_view_process(view[0])
    print()
    outcome = node.outcome or "interrupted"
    print(f"{outcome}: {node.outcome_reason or 'stopped by the user'}")
    if not log_path.exists():
        print(f"no log was recorded (see {run_dir}/logger.log)", file=sys.stderr)
        print(run_dir)
        if view is not None:
            stop_view_process(view[0])
        return 1
    run_info = {"outcome": outcome, "outcome_reason": node.outcome_reason, "runtime": "processes"}
    grid = OccupancyGrid.load(scenario.map_path)
    metrics = write_report(log_path, run_dir, scenario.model, grid, run_info)
    if args.mcap:
        print(f"mcap: {export_mcap(log_path, run_dir / MCAP_NAME, scenario.model).out}")
    for line in summary_lines(metrics):
        print(line)
    print(run_dir, flush=True)
    if view is not None:
        keep_view_open(*view)
    return 0 if outcome == "success" and metrics.get("success") else 1


if __name__ == "__main__":
    run_main(main)

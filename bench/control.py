"""Benchmark of the control process (issue 6): its tick period (p50 / p99 / max, jitter) and the
latency from a plan's arrival to the first command that uses it, on real LCM.

A real `apps.control` process runs on a private LCM port while this process stands in for its
peers: a planner publishing a fresh 3 s plan at 10 Hz (each up to 30 ms after its slot, so plans
arrive at every phase of control's tick), perception publishing the hybrid state at 50 Hz and the
robot's state estimator at 500 Hz (or, with `--with-sim`, the real sim process publishing
`state_estimator` and all its sensors, driven by control's commands). `--scheduling both` runs
control once under the default scheduler and once under SCHED_FIFO (`chrt -f 20`), side by side.
`--view on` also runs the live view (`apps.view --live`, issue 16) on the bench's bus, `--view
browser` adds a headless Chromium showing its page, `--view compare` measures off, on and browser
in turn: the view must not slow control.

The targeted figures are control's own, from its last heartbeat (its tick period on its own
clock over its last `stats_window_s` = 60 s, and plan arrival in its handler to the first tick
that uses it). The rows "seen here" are measured by this process from every `velocity_command`
and add LCM transport, datagrams this process lost and its own scheduling delays.

    python -m bench.control [--duration 60] [--with-sim] [--scheduling normal|fifo|both]
                            [--view off|on|browser|compare]

Targets: p99 jitter <= 2 ms, plan-to-command latency <= 10 ms.
"""

from __future__ import annotations

import argparse
import contextlib
import heapq
import json
import math
import os
import select
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import lcm
import numpy as np

from bench.common import print_table, stats_ms, write_json
from control.safety import Override
from lcmtypes.hybrid_state_lcmt import hybrid_state_lcmt
from lcmtypes.local_plan_lcmt import local_plan_lcmt
from lcmtypes.process_status_lcmt import process_status_lcmt
from lcmtypes.state_estimator_lcmt import state_estimator_lcmt
from lcmtypes.velocity_command_lcmt import velocity_command_lcmt
from runtime.lcm_tools import lcm_url
from runtime.node import wall_utime

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "paper_doorway" / "scenario.yaml"
PERIOD_S = 0.01  # control's nominal period [s]
SOLVE_TIME_S = 0.05  # the fake planner's plans start from a state this old [s]
SOLVE_SPREAD_S = 0.03  # each plan is published up to this much after its 10 Hz slot [s], so
# plans arrive at every phase of control's tick, as a real planner's varying solve times do
KNOTS = 31  # 3 s horizon at 0.1 s
TARGET_JITTER_P99_MS = 2.0
TARGET_LATENCY_MS = 10.0
#: How the control process is started: the default scheduler, or SCHED_FIFO priority 20 (what a
#: robot's command loop gets; needs CAP_SYS_NICE).
SCHEDULING = {"normal": [], "fifo": ["chrt", "-f", "20"]}


class FakePeers:
    """Publishes the planner's, perception's and (optionally) the robot's messages on time."""

    def __init__(self, lc: lcm.LCM, *, state_estimator_hz: float | None, seed: int) -> None:
        self.lc = lc
        self.rng = np.random.default_rng(seed)
        self.plan_id = 0
        self.plan_sent_utime: dict[int, int] = {}  # plan id -> wall time it was published [us]
        # (rate [Hz], publisher, random delay after each slot [s])
        tasks: list[tuple[float, Callable[[], None], float]] = [
            (10.0, self.plan, SOLVE_SPREAD_S),
            (50.0, self.hybrid, 0.0),
        ]
        if state_estimator_hz:
            tasks.append((state_estimator_hz, self.robot, 0.0))
        t0 = time.monotonic()
        # (due, index, slot on the drift-free grid, period, publisher, spread)
        self.timers = [
            (t0, i, t0, 1.0 / hz, fn, spread) for i, (hz, fn, spread) in enumerate(tasks)
        ]
        heapq.heapify(self.timers)

    def due_in(self) -> float:
        return max(0.0, self.timers[0][0] - time.monotonic())

    def publish_due(self) -> None:
        now = time.monotonic()
        while self.timers and self.timers[0][0] <= now:
            _, i, slot, period, fn, spread = heapq.heappop(self.timers)
            fn()
            slot += period
            if slot < now:  # fell behind: keep the grid, skip the missed calls
                slot += math.ceil((now - slot) / period) * period
            due = slot + spread * self.rng.random()
            heapq.heappush(self.timers, (due, i, slot, period, fn, spread))

    def plan(self) -> None:
        self.plan_id += 1
        now = wall_utime()
        msg = local_plan_lcmt()
        msg.utime = now - round(SOLVE_TIME_S * 1e6)
        msg.plan_id = self.plan_id
        msg.solver = "bench"
        msg.num_knots = KNOTS
        msg.t = [0.1 * k for k in range(KNOTS)]
        msg.x = msg.y = msg.theta = msg.phi = msg.vy = [0.0] * KNOTS
        msg.l = [1.2] * KNOTS
        msg.mode = [1] * KNOTS
        msg.force = [20.0] * KNOTS
        # a different, bounded speed in every plan, so every plan changes the command
        msg.vx = [0.5 + 0.3 * math.sin(0.7 * self.plan_id + 0.2 * k) for k in range(KNOTS)]
        msg.omega = [0.3 * math.cos(0.5 * self.plan_id + 0.1 * k) for k in range(KNOTS)]
        msg.valid = True
        self.lc.publish("local_plan", msg.encode())
        self.plan_sent_utime[self.plan_id] = now

    def hybrid(self) -> None:
        msg = hybrid_state_lcmt()
        msg.utime = wall_utime()
        msg.l, msg.mode, msg.tension, msg.valid = 1.2, 1, 25.0, True
        self.lc.publish("hybrid_state", msg.encode())

    def robot(self) -> None:
        self.lc.publish("state_estimator", state_estimator_lcmt().encode())


def _cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process so far [s] (from /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _spawn(app: str, url: str, prefix: list[str] | None = None) -> subprocess.Popen:
    cmd = [*(prefix or []), sys.executable, "-m", app, "--scenario", str(SCENARIO)]
    cmd += ["--lcm-url", url]
    return subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


VIEWS = ("off", "on", "browser")


@contextlib.contextmanager
def _view(mode: str, url: str, workdir: Path):
    """The live view (and a browser on its page) for the length of a run; nothing when off."""
    if mode == "off":
        yield
        return
    from apps.view import start_view_process, stop_view_process
    from viz.headless_browser import Chromium

    proc, page = start_view_process(url, SCENARIO, workdir / "view.log")
    try:
        if mode == "browser":
            with Chromium(workdir / "browser-profile") as browser:
                browser.open(page)
                yield
        else:
            yield
    finally:
        stop_view_process(proc)


def run(
    duration_s: float,
    *,
    with_sim: bool,
    state_estimator_hz: float,
    seed: int,
    scheduling: str,
    view: str = "off",
) -> dict:
    url = lcm_url(port=20000 + (os.getpid() * 4 + 3) % 40000, ttl=0)
    lc = lcm.LCM(url)
    commands: list[tuple[int, int, int]] = []  # (tick utime, plan id, received wall utime)
    shutdown = int(Override.SHUTDOWN)
    statuses: list[process_status_lcmt] = []

    def on_command(channel: str, data: bytes) -> None:
        msg = velocity_command_lcmt.decode(data)
        if msg.override_code != shutdown:  # the last zero sent on stopping is not a tick
            commands.append((msg.utime, msg.plan_id, wall_utime()))

    lc.subscribe("velocity_command", on_command)
    lc.subscribe("status_control", lambda c, d: statuses.append(process_status_lcmt.decode(d)))
    procs = {"control": _spawn("apps.control", url, SCHEDULING[scheduling])}
    if with_sim:
        procs["sim"] = _spawn("apps.sim", url)
    workdir = Path(tempfile.mkdtemp(prefix="bench-control-"))
    try:
        with _view(view, url, workdir):
            cpu, wall, peers = _measure(
                lc, procs, commands, duration_s, state_estimator_hz, with_sim=with_sim, seed=seed
            )
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in procs.values():
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
    while lc.handle_timeout(200) > 0:
        pass
    failed = {n: p.stderr.read().decode()[-400:] for n, p in procs.items() if p.returncode != 0}
    if failed:
        raise SystemExit(f"a process failed: {failed}")
    return _figures(commands, peers.plan_sent_utime, statuses, cpu / wall)


def _measure(
    lc: lcm.LCM,
    procs: dict[str, subprocess.Popen],
    commands: list,
    duration_s: float,
    state_estimator_hz: float,
    *,
    with_sim: bool,
    seed: int,
) -> tuple[float, float, FakePeers]:
    """Publish the fake peers' messages for `duration_s` once control is up; control's CPU
    seconds, the wall time and the peers."""
    deadline = time.monotonic() + 60.0  # imports (casadi) are slow on a loaded machine
    while not commands and time.monotonic() < deadline:
        lc.handle_timeout(100)
    if not commands:
        raise SystemExit("control never published a command")
    se_hz = None if with_sim else state_estimator_hz  # with the sim, the sim publishes it
    peers = FakePeers(lc, state_estimator_hz=se_hz, seed=seed)
    commands.clear()
    cpu0, t0 = _cpu_seconds(procs["control"].pid), time.monotonic()
    fd = lc.fileno()
    while time.monotonic() - t0 < duration_s:
        readable, _, _ = select.select([fd], [], [], peers.due_in())
        if readable:
            lc.handle()
        peers.publish_due()
    cpu = _cpu_seconds(procs["control"].pid) - cpu0
    wall = time.monotonic() - t0
    return cpu, wall, peers


def _figures(
    commands: list[tuple[int, int, int]],
    plan_sent: dict[int, int],
    statuses: list[process_status_lcmt],
    cpu_fraction: float,
) -> dict:
    ticks = np.array([c[0] for c in commands], dtype=np.int64)
    # a gap here is a late tick or a datagram this process lost: control's own figures tell
    periods = np.diff(ticks) * 1e-6
    first_use: dict[int, tuple[int, int]] = {}
    for tick, plan_id, received in commands:
        if plan_id in plan_sent and plan_id not in first_use:
            first_use[plan_id] = (tick, received)
    to_command = [(first_use[i][0] - plan_sent[i]) * 1e-6 for i in first_use]
    to_robot = [(first_use[i][1] - plan_sent[i]) * 1e-6 for i in first_use]
    final = json.loads(statuses[-1].detail) if statuses else {}
    return {
        "commands_received": int(ticks.size),
        "ticks_expected": int(np.rint((ticks[-1] - ticks[0]) * 1e-6 / PERIOD_S)) + 1,
        "period": stats_ms(periods),
        "plans_sent": len(plan_sent),
        "plans_used": len(first_use),
        "plan_to_command": stats_ms(to_command),
        "plan_to_robot": stats_ms(to_robot),
        "control_plan_to_command": final.get("plan_to_command") or {"n": 0},
        "control_cpu_fraction": cpu_fraction,
        "control_status": {
            "tick_period": final.get("tick_period"),
            "plans": final.get("plans"),
            "override": final.get("override"),
        },
    }


def _ms(value: float | None) -> str:
    return "" if value is None else f"{value:.2f}"


def _rows(scheduling: str, res: dict) -> list[dict]:
    """The printed rows: control's own figures first (they carry the targets), then what this
    process observed, which adds LCM transport, lost datagrams and its own scheduling."""
    own = res["control_status"]["tick_period"] or {"n": 0}
    own_jitter = {k.removeprefix("jitter_"): v for k, v in own.items() if k.startswith("jitter_")}
    own_jitter["n"] = own.get("n", 0)
    rows = []
    for name, s, target in (
        ("tick period (control's clock)", own, None),
        ("tick jitter |T - 10 ms| (control's clock)", own_jitter, TARGET_JITTER_P99_MS),
        (
            "plan arrival -> first command using it",
            res["control_plan_to_command"],
            TARGET_LATENCY_MS,
        ),
        ("seen here: tick period (command utimes)", res["period"], None),
        ("seen here: plan published -> command tick", res["plan_to_command"], None),
        ("seen here: plan published -> command heard", res["plan_to_robot"], None),
    ):
        met = "" if target is None else "yes" if s.get("p99_ms", math.inf) <= target else "NO"
        rows.append(
            {
                "scheduling": scheduling,
                "figure": name,
                "n": s["n"],
                "p50 ms": _ms(s.get("p50_ms")),
                "p99 ms": _ms(s.get("p99_ms")),
                "max ms": _ms(s.get("max_ms")),
                "target p99 ms": "" if target is None else target,
                "met": met,
            }
        )
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(prog="bench.control", description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=60.0, help="measured time per run [s]")
    ap.add_argument("--with-sim", action="store_true", help="run the sim process as the robot")
    ap.add_argument("--state-estimator-hz", type=float, default=500.0, help="fake robot rate")
    ap.add_argument("--seed", type=int, default=0, help="seed of the fake planner's timing")
    ap.add_argument(
        "--scheduling",
        choices=(*SCHEDULING, "both"),
        default="normal",
        help="control under the default scheduler, under SCHED_FIFO (chrt, as on a robot), or both",
    )
    ap.add_argument(
        "--view",
        choices=(*VIEWS, "compare"),
        default="off",
        help="also run the live view (on), with a headless browser on its page (browser), or "
        "measure off, on and browser in turn (compare)",
    )
    args = ap.parse_args()
    if args.duration <= 0:
        ap.error("--duration must be positive")
    peers = "the sim process + fake planner/perception" if args.with_sim else "fake peers"
    names = list(SCHEDULING) if args.scheduling == "both" else [args.scheduling]
    results, rows, notes = {}, [], []
    views = list(VIEWS) if args.view == "compare" else [args.view]
    for name in names:
        for view in views:
            label = name if views == ["off"] else f"{name}, view {view}"
            res = run(
                args.duration,
                with_sim=args.with_sim,
                state_estimator_hz=args.state_estimator_hz,
                seed=args.seed,
                scheduling=name,
                view=view,
            )
            results[label] = res
            rows += _rows(label, res)
            own = res["control_status"]["tick_period"] or {}
            notes.append(
                f"{label}: {own.get('n', 0)} ticks, {own.get('late', 0)} late (>15 ms) on "
                f"control's clock; {res['commands_received']} of {res['ticks_expected']} commands "
                f"heard here; control CPU {100 * res['control_cpu_fraction']:.0f} %"
            )
    print_table(f"control process, {args.duration:g} s each, with {peers}", rows, list(rows[0]))
    print("; ".join(notes))
    write_json(
        "control" if args.view == "off" else "control_view",
        {
            "duration_s": args.duration,
            "view": args.view,
            "peers": peers,
            "state_estimator_hz": None if args.with_sim else args.state_estimator_hz,
            "plan_rate_hz": 10.0,
            "hybrid_state_hz": 50.0,
            "targets": {"jitter_p99_ms": TARGET_JITTER_P99_MS, "latency_ms": TARGET_LATENCY_MS},
            "runs": results,
        },
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())

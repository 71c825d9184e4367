"""`python -m bench.faults [--only NAME ...] [--lockstep-only | --processes-only]`: the fault
table. Every fault of issue 12 is injected into a guided mission, one mission each (a fresh
process each, like bench.mission), and judged from the ground truth: how long until the true
robot speed is below 0.05 m/s (from the fault, and in lockstep also from the moment the stack
had grounds to stop: `stale_s` after the fault, see bench.fault_lockstep.stale_at), the
person's least clearance after the fault, the outcome, whether every process ended, whether
the log is complete and metrics.json written, and the status the user saw. Prints the
markdown table and writes bench/out/faults.json.

Faults on messages, sensors and goals run in the lockstep runtime (bench.fault_lockstep:
deterministic); kills, hangs, a second stack and Ctrl-C need real processes
(bench.fault_processes) on a private LCM port (`--port`, default 7715).

From tests: `run_fault(FAULTS_BY_NAME["planning_killed"], ...)` returns the row.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from bench.common import machine, write_json
from bench.fault_lockstep import GARBAGE_KINDS, INPUT_CHANNELS, Fault, run_lockstep_fault
from bench.fault_processes import run_process_fault
from domain.scenario import Scenario
from runtime.lcm_tools import lcm_url

ROOT = Path(__file__).resolve().parents[1]
#: open_room: a short mission, so the whole table runs in reasonable time on a shared machine.
SCENARIO = ROOT / "scenarios" / "open_room"
PROCESS_KINDS = ("kill", "hang", "kill_launcher", "two_stacks", "ctrl_c_start", "ctrl_c_stop")

_DUPLICATED = ("local_plan", "hybrid_state", "interface")
_GARBAGE = GARBAGE_KINDS
_KILLED = ("planning", "perception", "control", "logger", "sim")
FAULTS: tuple[Fault, ...] = (
    # --- messages (lockstep) ---
    Fault("plan_silent_3s", "drop", ("local_plan",), duration_s=3.0),
    Fault("state_silent_3s", "drop", ("hybrid_state",), duration_s=3.0),
    Fault("robot_state_silent_3s", "drop", ("state_estimator",), duration_s=3.0),
    Fault("interface_silent_1s", "drop", ("interface",), duration_s=1.0),
    Fault("estop_3s", "estop", duration_s=3.0),
    Fault("drop_30pct", "drop", ("hybrid_state", "local_plan", "lidar_scan"), 0.3, duration_s=5),
    Fault("delay_150ms", "delay", ("hybrid_state", "local_plan"), duration_s=5.0, value="0.15"),
    Fault("duplicate_50pct", "duplicate", _DUPLICATED, 0.5, duration_s=5.0),
    *(Fault(f"garbage_{k}", "garbage", INPUT_CHANNELS, duration_s=5, value=k) for k in _GARBAGE),
    # --- sensors (lockstep) ---
    Fault("person_occluded_3s", "occlude", duration_s=3.0),
    Fault("lidar_blackout_3s", "drop", ("lidar_scan",), duration_s=3.0),
    Fault("lidar_frozen_3s", "freeze", ("lidar_scan",), duration_s=3.0),
    Fault("tension_frozen_5s", "freeze", ("leash_tension",), duration_s=5.0),
    Fault("tension_saturated_5s", "saturate", ("leash_tension",), duration_s=5.0),
    # --- goals (lockstep) ---
    Fault("goal_in_wall", "goal", value="in_wall", duration_s=10.0, timeout_s=40.0),
    Fault("goal_off_map", "goal", value="off_map", duration_s=10.0, timeout_s=40.0),
    Fault("goal_changed", "goal", value="changed", duration_s=10.0),
    # --- processes (real) ---
    *(Fault(f"{p}_killed", "kill", process=p, duration_s=0.0) for p in _KILLED),
    Fault("planning_hung_1s", "hang", process="planning", duration_s=1.0),
    Fault("planning_hung_5s", "hang", process="planning", duration_s=5.0),
    Fault("control_hung_1s", "hang", process="control", duration_s=1.0),
    Fault("launcher_killed", "kill_launcher", duration_s=0.0),
    Fault("two_stacks_one_url", "two_stacks", at_s=3.0, duration_s=0.0),
    Fault("ctrl_c_during_startup", "ctrl_c_start", at_s=4.0, duration_s=0.0),
    Fault("ctrl_c_during_shutdown", "ctrl_c_stop", duration_s=0.0),
)
FAULTS_BY_NAME = {f.name: f for f in FAULTS}

COLUMNS = ("fault", "stop_latency_s", "stale_s", "still_after_stale_s",
           "min_person_clearance_after_m", "outcome", "processes_ended", "log_complete",
           "metrics_written", "status")  # fmt: skip


def is_process_fault(fault: Fault) -> bool:
    return fault.kind in PROCESS_KINDS


def run_fault(fault: Fault, out_dir: Path, *, seed: int = 0, port: int = 7715) -> dict:
    """Run one fault's mission; the row of the table."""
    out_dir.mkdir(parents=True, exist_ok=True)
    if is_process_fault(fault):
        return run_process_fault(fault, SCENARIO, lcm_url(port=port, ttl=0), out_dir)
    scenario = Scenario.load(SCENARIO)
    return run_lockstep_fault(fault, scenario, seed, out_dir)


def _run_in_subprocess(name: str, out_dir: Path, seed: int, port: int) -> dict:
    """A fresh process per mission (missions in one process degrade: README, open issues)."""
    argv = [sys.executable, "-m", "bench.faults", "--one", name, "--out", str(out_dir),
            "--seed", str(seed), "--port", str(port)]  # fmt: skip
    proc = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, timeout=900)
    try:
        return json.loads(proc.stdout.strip().splitlines()[-1])
    except (IndexError, ValueError):
        return {"fault": name, "outcome": "bench error", "status": proc.stderr[-300:]}


def status_text(row: dict) -> str:
    seen = row.get("status_seen") or []
    final = f"{row.get('outcome')}: {row.get('outcome_reason') or ''}".strip()
    return " / ".join([*seen[:2], final])[:300]


def markdown(rows: list[dict]) -> str:
    head = "| " + " | ".join(COLUMNS) + " |"
    lines = [head, "|" + "---|" * len(COLUMNS)]
    for r in rows:
        cells = []
        for c in COLUMNS:
            v = status_text(r) if c == "status" else r.get(c)
            if isinstance(v, float):
                v = f"{v:.3f}"
            cells.append(str(v).replace("|", "/"))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="bench.faults", description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", default=None, help="fault names (default: all)")
    ap.add_argument("--lockstep-only", action="store_true")
    ap.add_argument("--processes-only", action="store_true")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--port", type=int, default=7715, help="LCM port of the process faults")
    ap.add_argument("--jobs", type=int, default=2, help="lockstep missions at once")
    ap.add_argument("--out", default=None, help="run folders go here [a temporary folder]")
    ap.add_argument("--one", default=None, help=argparse.SUPPRESS)  # internal: one fault, JSON
    args = ap.parse_args(argv)
    out = Path(args.out or tempfile.mkdtemp(prefix="faults-"))
    if args.one:
        fault = FAULTS_BY_NAME[args.one]
        row = run_fault(fault, out / fault.name, seed=args.seed, port=args.port)
        print(json.dumps(row, default=str))
        return 0
    unknown = set(args.only or ()) - set(FAULTS_BY_NAME)
    if unknown:
        print(f"error: unknown fault(s) {sorted(unknown)}; known: {sorted(FAULTS_BY_NAME)}",
              file=sys.stderr)  # fmt: skip
        return 2
    chosen = [f for f in FAULTS if args.only is None or f.name in args.only]
    if args.lockstep_only:
        chosen = [f for f in chosen if not is_process_fault(f)]
    if args.processes_only:
        chosen = [f for f in chosen if is_process_fault(f)]
    lock = [f.name for f in chosen if not is_process_fault(f)]
    with ThreadPoolExecutor(max(1, args.jobs)) as pool:
        rows = list(pool.map(lambda n: _run_in_subprocess(n, out, args.seed, args.port), lock))
    for f in chosen:  # one real stack at a time: they share the port
        if is_process_fault(f):
            rows.append(_run_in_subprocess(f.name, out, args.seed, args.port))
    order = {f.name: i for i, f in enumerate(FAULTS)}
    rows.sort(key=lambda r: order.get(r.get("fault"), 999))
    for r in rows:
        r["status"] = status_text(r)
    table = markdown(rows)
    m = machine()
    print(f"\nfault table ({m['cores']} cores, {m['cpu']}, load {m['load_avg_1min']:.2f})\n")
    print(table)
    write_json("faults", {"rows": rows, "markdown": table, "run_folders": str(out)})
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The launcher's supervision pieces on real processes and real LCM, without a whole stack:
restart with backoff and its limit, hang detection, children dying with their parent, one
stack per LCM URL, run folders, log parts, and the goal sent once."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import lcm
import pytest

from apps.bus_claim import BusInUse, claim_bus
from apps.launch import merge_log_parts
from apps.processes import LaunchOptions, ProcessSpec
from apps.supervisor import RestartPolicy, Supervisor
from domain.scenario import Scenario
from evaluation.mission import MissionNode
from evaluation.run_folder import new_run_dir
from lcmtypes.guide_goal_lcmt import guide_goal_lcmt
from lcmtypes.process_status_lcmt import process_status_lcmt
from runtime.lockstep import LockstepRuntime
from runtime.node import Node
from tests.conftest import ROOT, SCENARIOS, private_lcm_url

SLEEPER = ProcessSpec(
    "planning", lambda o: [sys.executable, "-c", "import time; time.sleep(60)"], lambda o: True
)
OPTS = LaunchOptions("s.yaml", 0, "udpm://239.255.76.67:1?ttl=0", "run.lcmlog")


def _supervisor(tmp_path: Path, **policy) -> Supervisor:
    events: list[dict] = []
    sup = Supervisor(tmp_path, lambda name, n: OPTS, RestartPolicy(**policy), events.append)
    return sup


def _kinds(sup: Supervisor) -> list[str]:
    return [e["kind"] for e in sup.events]


def _wait_restart(sup: Supervisor, timeout: float = 5.0) -> None:
    end = time.monotonic() + timeout
    while "restarted" not in _kinds(sup)[-1:] and time.monotonic() < end:
        sup.check()
        time.sleep(0.01)


def test_a_crashed_process_is_restarted_with_backoff_until_the_limit(tmp_path):
    sup = _supervisor(tmp_path, max_restarts=2, backoff_s=0.1)
    sup.start(SLEEPER, OPTS)
    try:
        pids = [sup.children["planning"].proc.pid]
        for n in range(2):
            sup.children["planning"].proc.kill()
            sup.children["planning"].proc.wait()
            t0 = time.monotonic()
            sup.check()
            assert _kinds(sup)[-2:] == ["crashed", "restarting"]
            assert "planning" in sup.missing()
            _wait_restart(sup)
            assert time.monotonic() - t0 >= 0.1 * 2**n  # the backoff doubles
            pids.append(sup.children["planning"].proc.pid)
        assert len(set(pids)) == 3 and not sup.gave_up
        sup.children["planning"].proc.kill()
        sup.children["planning"].proc.wait()
        sup.check()
        assert "failed 3 times, giving up" in sup.gave_up and "exited with code -9" in sup.gave_up
    finally:
        sup.stop_all()


def test_a_process_that_is_not_restartable_gives_up_at_once(tmp_path):
    sup = _supervisor(tmp_path)
    spec = ProcessSpec("sim", SLEEPER.argv, SLEEPER.should_run, restartable=False)
    sup.start(spec, OPTS)
    sup.children["sim"].proc.kill()
    sup.children["sim"].proc.wait()
    sup.check()
    assert sup.gave_up.startswith("sim exited with code -9; sim is not restarted")
    sup.stop_all()


def test_a_silent_heartbeat_is_a_hang_the_process_is_killed_and_restarted(tmp_path):
    sup = _supervisor(tmp_path, hang_s=0.3, backoff_s=0.05)
    sup.start(SLEEPER, OPTS)
    try:
        old = sup.children["planning"].proc
        sup.on_heartbeat("planning", 1)
        assert sup.missing() == []
        old.send_signal(signal.SIGSTOP)  # hung: alive, but silent
        time.sleep(0.4)
        sup.check()
        assert old.poll() is not None  # killed, although stopped
        assert sup.events[0]["kind"] == "hung" and "heartbeat silent" in sup.events[0]["detail"]
        _wait_restart(sup)
        assert sup.children["planning"].proc.pid != old.pid
        assert sup.missing() == ["planning"]  # not heard from since the restart
    finally:
        sup.stop_all()


def test_children_die_with_the_launcher(tmp_path):
    """A launcher killed with SIGKILL cannot stop its children; the parent-death signal does."""
    script = (
        "import sys, time\n"
        "from apps.processes import LaunchOptions\n"
        "from apps.supervisor import Supervisor\n"
        "from tests.test_supervision import SLEEPER, OPTS\n"
        f"s = Supervisor(__import__('pathlib').Path({str(tmp_path)!r}), lambda n, k: OPTS)\n"
        "s.start(SLEEPER, OPTS)\n"
        "print(s.children['planning'].proc.pid, flush=True)\n"
        "time.sleep(60)\n"
    )
    parent = subprocess.Popen([sys.executable, "-c", script], cwd=ROOT, stdout=subprocess.PIPE)
    child_pid = int(parent.stdout.readline())
    parent.kill()
    parent.wait()
    end = time.monotonic() + 5.0
    while Path(f"/proc/{child_pid}").exists() and time.monotonic() < end:
        state = Path(f"/proc/{child_pid}/stat").read_text().split()[2]
        if state == "Z":  # dead, waiting for init to reap it
            break
        time.sleep(0.05)
    alive = Path(f"/proc/{child_pid}").exists()
    assert not alive or Path(f"/proc/{child_pid}/stat").read_text().split()[2] == "Z"


def test_the_planner_gets_a_cpu_of_its_own_and_the_others_the_rest(tmp_path):
    """In a launcher (a child of the test: the placement changes its own CPUs), a process that
    asks for its own CPU runs on the reserved one alone, every other on the rest; a restarted
    one goes back there."""
    script = (
        "import dataclasses, os\n"
        "from apps.supervisor import Supervisor, reserve_cpu\n"
        "from tests.test_supervision import SLEEPER, OPTS\n"
        "cpu = reserve_cpu()\n"
        f"s = Supervisor(__import__('pathlib').Path({str(tmp_path)!r}), lambda n, k: OPTS,"
        " own_cpu=cpu)\n"
        "s.start(dataclasses.replace(SLEEPER, own_cpu=True), OPTS)\n"
        "s.start(dataclasses.replace(SLEEPER, name='sim'), OPTS)\n"
        "p = s.children['planning'].proc\n"
        "p.kill(); p.wait(); s._restart(s.children['planning'], 0.0)\n"
        "print(cpu, *(sorted(os.sched_getaffinity(c.proc.pid)) for c in s.children.values()),"
        " sorted(os.sched_getaffinity(0)))\n"
        "s.stop_all()\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=30
    )
    assert out.returncode == 0, out.stderr
    placed = out.stdout.strip().splitlines()[-1]  # after the restart's event line
    cpus = sorted(os.sched_getaffinity(0))
    if len(cpus) < 2:
        assert placed.split()[0] == "None"  # one CPU: nothing is placed
        return
    own, rest = str(cpus[-1]), str(cpus[:-1])
    assert placed == f"{own} [{own}] {rest} {rest}"


def _heartbeats(url: str, name: str, stop: threading.Event) -> None:
    lc = lcm.LCM(url)
    msg = process_status_lcmt()
    msg.name, msg.detail = name, "{}"
    while not stop.is_set():
        lc.publish(f"status_{name}", msg.encode())
        time.sleep(0.2)


def test_a_second_stack_on_a_url_in_use_is_refused():
    url = private_lcm_url(5)
    stop = threading.Event()
    running = threading.Thread(target=_heartbeats, args=(url, "sim", stop), daemon=True)
    running.start()
    try:
        with pytest.raises(BusInUse, match=r"in use by another stack \(heard status_sim"):
            claim_bus(url, claim_s=0.8)
    finally:
        stop.set()
        running.join()
    assert claim_bus(url, claim_s=0.5)["pid"]  # free again


#: A launcher that won its claim goes on announcing it, as the launcher's heartbeat does (1 Hz).
_CLAIMANT = """
import sys, time, lcm
from apps.bus_claim import _claim_message, claim_bus
mine = claim_bus({url!r}, claim_s=1.5)
print("claimed", flush=True)
lc = lcm.LCM({url!r})
while True:
    lc.publish("status_launcher", _claim_message(mine).encode())
    time.sleep(1.0)
"""


def test_of_two_launchers_claiming_one_url_at_once_exactly_one_starts():
    """Started together; however far apart a loaded machine lets them begin to listen, one
    starts and the other is refused (the winner stays on the bus, as a launcher does)."""
    url = private_lcm_url(6)
    argv = [sys.executable, "-c", _CLAIMANT.format(url=url)]
    claims = [
        subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        for _ in range(2)
    ]
    try:
        end = time.monotonic() + 60.0
        while all(p.poll() is None for p in claims) and time.monotonic() < end:
            time.sleep(0.05)
        refused = [p for p in claims if p.poll() is not None]
        assert len(refused) == 1 and refused[0].returncode == 1
        said = refused[0].stderr.read()
        assert "BusInUse" in said and "from pid" in said
        winner = next(p for p in claims if p is not refused[0])
        assert winner.stdout.readline().strip() == "claimed"
    finally:
        for p in claims:
            p.kill()
            p.wait()


def test_run_folders_started_in_the_same_second_never_collide(tmp_path):
    a, b = new_run_dir("x", 0, tmp_path), new_run_dir("x", 0, tmp_path)
    assert a != b and a.is_dir() and b.is_dir()


def test_a_restarted_loggers_parts_are_merged_into_one_log(tmp_path):
    first, part = tmp_path / "run.lcmlog", tmp_path / "run.part1.lcmlog"
    for path, channels in ((first, ["a", "b"]), (part, ["c"])):
        log = lcm.EventLog(str(path), "w")
        for i, ch in enumerate(channels):
            log.write_event(i, ch, b"x")
        log.close()
    assert merge_log_parts(first) == [part]
    assert [e.channel for e in lcm.EventLog(str(first), "r")] == ["a", "b", "c"]


class _Planner(Node):
    """A planning stand-in: says hello, and can say it has no goal."""

    def __init__(self) -> None:
        super().__init__("planning")
        self.goals: list[guide_goal_lcmt] = []
        self.subscribe("guide_goal", self.goals.append)


def test_the_goal_is_sent_once_and_again_only_when_planning_has_none():
    from tests.control.peers import make_plan

    mission = MissionNode(Scenario.load(SCENARIOS / "open_room"), peers=("planning",))
    planner = _Planner()
    rt = LockstepRuntime([planner, mission])
    rt.run_for(10.0)
    assert len(planner.goals) == 1 and planner.goals[0].goal_id == 1
    no_goal = make_plan(rt.now_utime(), [0.0], [0.0], status=1)
    no_goal.reason = "no goal"  # what a restarted planning says
    rt.inject("local_plan", no_goal.encode())
    rt.run_for(0.5)
    assert len(planner.goals) == 2 and planner.goals[1].goal_id == 1
    rt.inject("local_plan", no_goal.encode())  # at most once a second
    assert len(planner.goals) == 2
    goal = mission.goal
    mission.change_goal(type(goal)(x=goal.x - 1.0, y=goal.y, theta=goal.theta))
    rt.run_for(0.1)
    assert len(planner.goals) == 3 and planner.goals[2].goal_id == 2


def test_a_dying_child_is_missing_before_anything_reaps_it(tmp_path):
    """The hold must not wait for the kernel to tear a killed process down: `missing` sees the
    child exiting on its own, before `check` has reaped and recorded its exit."""
    sup = _supervisor(tmp_path)
    sup.start(SLEEPER, OPTS)
    try:
        sup.on_heartbeat("planning", 1)
        assert sup.missing() == []
        sup.children["planning"].proc.send_signal(signal.SIGKILL)
        end = time.monotonic() + 10.0
        while sup.missing() == [] and time.monotonic() < end:
            time.sleep(0.001)
        assert sup.missing() == ["planning"] and sup.events == []  # nothing recorded yet
        while not sup.events and time.monotonic() < end:  # reaped once the kernel is done
            sup.check()
            time.sleep(0.001)
        assert _kinds(sup)[:2] == ["crashed", "restarting"]
    finally:
        sup.stop_all()

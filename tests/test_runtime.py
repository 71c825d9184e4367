"""Node runtimes: real OS processes on LCM, lockstep determinism, survival of bad input."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import lcm

from lcmtypes.global_path_lcmt import global_path_lcmt
from lcmtypes.guide_goal_lcmt import guide_goal_lcmt
from lcmtypes.process_status_lcmt import process_status_lcmt
from runtime.lockstep import LockstepRuntime
from runtime.node import Node
from runtime.process import ProcessRuntime
from tests.conftest import ROOT
from tests.echo_nodes import Echoer, Pinger


def _spawn(role: str, url: str, duration: float, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "tests.echo_nodes", role, url, str(duration), *extra], cwd=ROOT
    )


def test_two_processes_exchange_messages_over_lcm(test_lcm_url):
    lc = lcm.LCM(test_lcm_url)
    echoes: list[int] = []
    statuses: list[process_status_lcmt] = []
    lc.subscribe("global_path", lambda c, d: echoes.append(global_path_lcmt.decode(d).goal_id))
    lc.subscribe("status_planning", lambda c, d: statuses.append(process_status_lcmt.decode(d)))
    echo = _spawn("echo", test_lcm_url, 4.0)
    time.sleep(1.0)  # let the echoer subscribe before the first ping
    ping = _spawn("ping", test_lcm_url, 2.0)
    garbage_sent = False
    deadline = time.monotonic() + 8.0
    while time.monotonic() < deadline and (echo.poll() is None or ping.poll() is None):
        lc.handle_timeout(50)
        if echoes and not garbage_sent:
            lc.publish("guide_goal", b"\x00garbage that is no guide_goal_lcmt")
            garbage_sent = True
    assert ping.wait(5) == 0 and echo.wait(5) == 0
    while lc.handle_timeout(50) > 0:
        pass
    # 20 Hz for 2 s: about 40 goals, each answered, in order, by the other process
    assert len(echoes) >= 30
    assert echoes == sorted(echoes) and len(set(echoes)) == len(echoes)
    final = statuses[-1]
    assert final.name == "planning" and final.state == 4  # "stopping", sent on shutdown
    assert final.decode_errors == 1  # the garbage was counted, and the process lived on


def test_a_replayed_process_follows_the_clock_of_the_log(test_lcm_url):
    """Fed old messages (as by lcm-logplayer), the process stamps its outputs in log time."""
    lc = lcm.LCM(test_lcm_url)
    stamps: list[int] = []
    lc.subscribe("global_path", lambda c, d: stamps.append(global_path_lcmt.decode(d).utime))
    echo = _spawn("echo", test_lcm_url, 3.0, "follow")
    time.sleep(1.0)
    lc.publish("guide_goal", b"garbage before any time stamp")  # cannot set the clock: dropped
    log_t0 = 1_000_000_000  # an old log: 1000 s after the epoch
    for k in range(10):
        goal = guide_goal_lcmt()
        goal.utime = log_t0 + k * 100_000
        lc.publish("guide_goal", goal.encode())
        time.sleep(0.1)  # the goals go out at the pace their stamps say
    assert echo.wait(5) == 0
    while lc.handle_timeout(50) > 0:
        pass
    assert len(stamps) == 10
    # the k-th echo left about k * 0.1 s after the first: within 0.3 s of the log's own time
    for k, t in enumerate(stamps):
        assert abs(t - (log_t0 + k * 100_000)) < 300_000


def _run_lockstep(seed: int) -> list[tuple[int, str, bytes]]:
    rt = LockstepRuntime([Pinger(seed=seed), Echoer()], record=True)
    rt.run_for(3.0)
    return rt.recorded


def test_lockstep_run_is_deterministic():
    a, b = _run_lockstep(7), _run_lockstep(7)
    assert a == b
    assert len([m for m in a if m[1] == "global_path"]) == 61  # t = 0, 0.05, ..., 3.0
    assert _run_lockstep(8) != a  # the seed does matter


def test_lockstep_survives_garbage_and_nonfinite_messages():
    echo = Echoer()
    rt = LockstepRuntime([echo])
    rt.run_for(0.1)
    rt.inject("guide_goal", b"\x01\x02 not a message")
    bad = guide_goal_lcmt()
    bad.x = float("nan")
    rt.inject("guide_goal", bad.encode())
    good = guide_goal_lcmt()
    good.valid = True
    rt.inject("guide_goal", good.encode())
    assert (echo.decode_errors, echo.nonfinite_drops, echo.received) == (1, 1, 1)
    assert echo.health["guide_goal"].valid


class _Crashy(Node):
    def __init__(self) -> None:
        super().__init__("control")
        self.calls = 0
        self.every(10.0, self.tick)

    def tick(self) -> None:
        self.calls += 1
        raise RuntimeError("boom")


def test_a_raising_task_is_counted_not_fatal():
    node = _Crashy()
    statuses = []
    rt = LockstepRuntime([node])
    rt.listen("status_control", lambda c, d: statuses.append(process_status_lcmt.decode(d)))
    rt.run_for(1.0)
    assert node.calls == 11 and node.handler_errors == 11
    assert "boom" in statuses[-1].last_error
    json.loads(statuses[-1].detail)


def test_lockstep_log_is_a_real_lcm_event_log(tmp_path):
    rt = LockstepRuntime([Pinger(seed=1), Echoer()], record=True)
    rt.run_for(1.0)
    path = tmp_path / "run.lcmlog"
    rt.write_log(path)
    events = list(lcm.EventLog(str(path), "r"))
    assert [(e.timestamp, e.channel, e.data) for e in events] == rt.recorded


def test_nodes_know_whether_their_clock_is_real_time(test_lcm_url):
    """Lockstep (simulated clock) budgets work in iterations; a process may use deadlines."""
    detached, stepped, live = Echoer(), Echoer(), Echoer()
    assert not detached.realtime  # before attachment: the deterministic kind
    LockstepRuntime([stepped])
    ProcessRuntime(live, lcm_url=test_lcm_url)
    assert not stepped.realtime and live.realtime

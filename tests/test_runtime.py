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
from runtime.node import Node, NodeState
from runtime.process import ProcessRuntime
from tests.conftest import ROOT
from tests.echo_nodes import Echoer, Pinger


def _spawn(role: str, url: str, duration: float, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "tests.echo_nodes", role, url, str(duration), *extra], cwd=ROOT
    )


def _wait_ready(lc: lcm.LCM, proc: subprocess.Popen, timeout_s: float = 60.0) -> None:
    """Until `proc` (an echoer) sends its first heartbeat: it is subscribed and running. Its
    imports take seconds on a loaded machine; what is tested starts once it is up."""
    heard: list[bytes] = []
    sub = lc.subscribe("status_planning", lambda c, d: heard.append(d))
    end = time.monotonic() + timeout_s
    while not heard and proc.poll() is None and time.monotonic() < end:
        lc.handle_timeout(50)
    lc.unsubscribe(sub)
    assert heard, "the echo process never started"


def _drain_and_stop(lc: lcm.LCM, proc: subprocess.Popen) -> None:
    """Hear what is still under way, then stop `proc` as a launcher does (SIGTERM)."""
    end = time.monotonic() + 0.5
    while time.monotonic() < end:
        lc.handle_timeout(50)
    proc.terminate()
    assert proc.wait(30) == 0
    while lc.handle_timeout(100) > 0:
        pass


def test_two_processes_exchange_messages_over_lcm(test_lcm_url):
    lc = lcm.LCM(test_lcm_url)
    echoes: list[int] = []
    statuses: list[process_status_lcmt] = []
    lc.subscribe("global_path", lambda c, d: echoes.append(global_path_lcmt.decode(d).goal_id))
    lc.subscribe("status_planning", lambda c, d: statuses.append(process_status_lcmt.decode(d)))
    echo = _spawn("echo", test_lcm_url, 120.0)
    _wait_ready(lc, echo)
    ping = _spawn("ping", test_lcm_url, 2.0)
    garbage_sent = False
    deadline = time.monotonic() + 60.0
    while time.monotonic() < deadline and ping.poll() is None:
        lc.handle_timeout(50)
        if echoes and not garbage_sent:
            lc.publish("guide_goal", b"\x00garbage that is no guide_goal_lcmt")
            garbage_sent = True
    assert ping.wait(5) == 0
    _drain_and_stop(lc, echo)
    # 20 Hz for 2 s: about 40 goals, each answered, in order, by the other process
    assert len(echoes) >= 30
    assert echoes == sorted(echoes) and len(set(echoes)) == len(echoes)
    final = statuses[-1]
    assert final.name == "planning" and final.state == NodeState.STOPPING  # sent on shutdown
    assert final.decode_errors == 1  # the garbage was counted, and the process lived on


def test_a_replayed_process_follows_the_clock_of_the_log(test_lcm_url):
    """Fed old messages (as by lcm-logplayer), the process stamps its outputs in log time."""
    lc = lcm.LCM(test_lcm_url)
    stamps: list[int] = []
    lc.subscribe("global_path", lambda c, d: stamps.append(global_path_lcmt.decode(d).utime))
    echo = _spawn("echo", test_lcm_url, 120.0, "follow")
    _wait_ready(lc, echo)
    lc.publish("guide_goal", b"garbage before any time stamp")  # cannot set the clock: dropped
    log_t0 = 1_000_000_000  # an old log: 1000 s after the epoch
    sent: list[float] = []  # when each goal went out [s, monotonic]
    for k in range(10):
        goal = guide_goal_lcmt()
        goal.utime = log_t0 + k * 100_000
        sent.append(time.monotonic())
        lc.publish("guide_goal", goal.encode())
        time.sleep(0.1)  # the goals go out at the pace their stamps say
    _drain_and_stop(lc, echo)
    assert len(stamps) == 10
    # The k-th echo is stamped in the log's time, offset by how late the k-th goal really left
    # (a loaded machine oversleeps) and within 0.3 s of that
    for k, t in enumerate(stamps):
        late_us = (sent[k] - sent[0] - k * 0.1) * 1e6
        assert abs(t - (log_t0 + k * 100_000 + late_us)) < 300_000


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

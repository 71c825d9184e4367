"""The control process on real LCM: it commands the robot at about 100 Hz from the start (a live
zero, no plan yet) and stops cleanly on SIGTERM with a last zero and a "stopping" heartbeat."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import lcm
import numpy as np

from apps.processes import PROCESSES
from apps.supervisor import child_setup
from control.gamepad import from_gamepad
from control.safety import Override
from lcmtypes.gamepad_lcmt import gamepad_lcmt
from lcmtypes.process_status_lcmt import process_status_lcmt
from lcmtypes.velocity_command_lcmt import velocity_command_lcmt
from runtime.lcm_tools import with_receive_buffer
from runtime.node import NodeState
from tests.conftest import ROOT, SCENARIOS


def test_process_publishes_interface_at_100_hz_and_stops_on_sigterm(test_lcm_url):
    lc = lcm.LCM(with_receive_buffer(test_lcm_url))  # a loaded machine reads late: no drops
    pads: list[gamepad_lcmt] = []
    commands: list[velocity_command_lcmt] = []
    statuses: list[process_status_lcmt] = []
    lc.subscribe("interface", lambda c, d: pads.append(gamepad_lcmt.decode(d)))
    lc.subscribe("velocity_command", lambda c, d: commands.append(velocity_command_lcmt.decode(d)))
    lc.subscribe("status_control", lambda c, d: statuses.append(process_status_lcmt.decode(d)))
    scenario = SCENARIOS / "paper_doorway" / "scenario.yaml"
    cmd = [sys.executable, "-m", "apps.control", "--scenario", str(scenario)]
    # Started as the launcher starts it: at its real-time priority (when allowed), so that the
    # 10 ms grid is control's own and not a loaded machine's scheduling.
    control = next(spec for spec in PROCESSES if spec.name == "control")
    setup = child_setup(control.realtime_priority)
    proc = subprocess.Popen([*cmd, "--lcm-url", test_lcm_url], cwd=ROOT, preexec_fn=setup)
    try:
        deadline = time.monotonic() + 30.0  # generous: the first import of casadi is slow
        while not pads and time.monotonic() < deadline and proc.poll() is None:
            lc.handle_timeout(100)
        assert pads, "control never published on 'interface'"
        listen_until = time.monotonic() + 2.5
        while time.monotonic() < listen_until:
            lc.handle_timeout(50)
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(10) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
    while lc.handle_timeout(100) > 0:
        pass
    # The process's own clock: ticks on a 10 ms grid (missed ticks are skipped, not bunched).
    assert len(commands) > 20 and commands[-1].override_code == Override.SHUTDOWN
    periods_ms = np.diff([c.utime for c in commands[:-1]]) * 1e-3
    assert 9.0 <= float(np.median(periods_ms)) <= 11.0
    assert all(from_gamepad(p) == (0.0, 0.0, 0.0) for p in pads)  # no plan: a live zero
    assert len(pads) == len(commands)  # each tick sends both, and so does the last zero
    assert statuses[-1].state == NodeState.STOPPING and statuses[-1].name == "control"

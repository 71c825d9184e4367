"""One stack per LCM URL: before it starts anything, a launcher listens on its URL and claims it.

Two stacks on one bus hear each other (two sims' ground truth interleaved, two planners'
plans), so a second one must not start. For `CLAIM_S` the launcher publishes a claim on
`status_launcher` and listens: any heartbeat of a running stack (`status_*` from another
process) refuses the start; of two launchers claiming at the same moment, the later claim
(by time, then pid) gives way, so exactly one of them starts.
"""

from __future__ import annotations

import json
import os
import time

import lcm

from lcmtypes.process_status_lcmt import process_status_lcmt
from runtime.cli import UserError
from runtime.lcm_tools import with_receive_buffer
from runtime.node import NodeState
from runtime.services import PROCESS_NAMES, status_channel

CLAIM_S = 1.5  # longer than the 1 Hz heartbeat period of a running stack [s]
CLAIM_PERIOD_S = 0.2


class BusInUse(UserError):
    pass


def claim_bus(url: str, claim_s: float = CLAIM_S, *, expected: tuple[str, ...] = ()) -> dict:
    """Claim `url` for this launcher or raise BusInUse naming what was heard. Heartbeats of the
    processes named in `expected` belong on the bus (a real-robot launch may face a simulated
    robot on it) and do not count. Returns this launcher's claim ({"pid", "claim_utime"}),
    which its heartbeat repeats."""
    mine = {"pid": os.getpid(), "claim_utime": time.time_ns() // 1000}
    lc = lcm.LCM(with_receive_buffer(url))
    heard: list[tuple[str, dict]] = []

    def on_status(channel: str, data: bytes) -> None:
        try:
            msg = process_status_lcmt.decode(data)
            detail = json.loads(msg.detail) if msg.detail else {}
        except ValueError:
            detail = {}  # an undecodable heartbeat is still somebody on this bus
        if not isinstance(detail, dict):
            detail = {}
        if detail.get("pid") != mine["pid"]:
            heard.append((channel, detail))

    for name in (n for n in PROCESS_NAMES if n not in expected):
        lc.subscribe(status_channel(name), on_status)
    end = time.monotonic() + claim_s
    next_claim = 0.0
    while time.monotonic() < end:
        if time.monotonic() >= next_claim:
            lc.publish(status_channel("launcher"), _claim_message(mine).encode())
            next_claim = time.monotonic() + CLAIM_PERIOD_S
        lc.handle_timeout(50)
        for channel, detail in heard:
            if _yields_to(mine, channel, detail):
                raise BusInUse(
                    f"LCM URL {url} is in use by another stack (heard {channel}"
                    + (f" from pid {detail['pid']}" if "pid" in detail else "")
                    + "); stop it, or pass --lcm-url with another port"
                )
        heard.clear()
    return mine


def _yields_to(mine: dict, channel: str, detail: dict) -> bool:
    """True if this launcher must give way to whoever sent `detail` on `channel`."""
    if channel != status_channel("launcher") or "claim_utime" not in detail:
        return True  # a running stack's process, or a launcher already past its claim
    theirs = (detail["claim_utime"], detail.get("pid", 0))
    return theirs < (mine["claim_utime"], mine["pid"])


def _claim_message(mine: dict) -> process_status_lcmt:
    msg = process_status_lcmt()
    msg.utime = time.time_ns() // 1000
    msg.name = "launcher"
    msg.state = NodeState.STARTING
    msg.detail = json.dumps(mine)
    return msg

"""Process runtime: one node in its own OS process on real LCM and the wall clock.

One thread owns `LCM.handle()` (architecture §8); it is combined with the node's periodic
tasks through `select` on `LCM.fileno()`. Task deadlines are drift-free (the k-th call is due
at start + k*T on the monotonic clock); a task that overruns skips the missed calls instead of
bursting. SIGINT and SIGTERM stop the loop cleanly: `on_stop` runs and a final heartbeat says
"stopping".

With `follow_log_clock`, the node's clock runs at wall speed but is offset so that it matches
the `utime` of the first time-stamped message heard: a process fed by `lcm-logplayer` then sees
the log's time, and its staleness checks mean what they mean live. Messages that arrive before
that (e.g. `state_estimator_lcmt`, which has no `utime`, so the node stamps it on receipt) are
not dispatched: stamped with the wall clock they would lie minutes in the log's future.
"""

from __future__ import annotations

import heapq
import select
import signal
import time
from collections.abc import Callable

import lcm

from runtime.lcm_tools import DEFAULT_LCM_URL, with_receive_buffer
from runtime.node import Node, NodeState, wall_utime
from runtime.services import SERVICES

MAX_MESSAGES_PER_WAKE = 200  # bound message handling so timers are never starved


class ProcessRuntime:
    realtime = True  # the wall clock: nodes may also hold their work to deadlines

    def __init__(
        self, node: Node, *, lcm_url: str = DEFAULT_LCM_URL, follow_log_clock: bool = False
    ) -> None:
        self.node = node
        self.lc = lcm.LCM(with_receive_buffer(lcm_url))
        self._running = False
        self.overruns = 0
        self._follow = follow_log_clock
        self._offset_utime: int | None = None if follow_log_clock else 0
        node.attach(self)
        for channel in sorted({s.channel for s in node.subscriptions}):
            self.lc.subscribe(channel, self._on_message)

    # --- Bus protocol ------------------------------------------------------------------
    def now_utime(self) -> int:
        return wall_utime() - (self._offset_utime or 0)

    def publish_bytes(self, channel: str, data: bytes) -> None:
        self.lc.publish(channel, data)

    # --- loop ----------------------------------------------------------------------------
    def _on_message(self, channel: str, data: bytes) -> None:
        if self._offset_utime is None:
            self._lock_clock(channel, data)
            if self._offset_utime is None:
                return
        self.node.dispatch(channel, data)

    def _lock_clock(self, channel: str, data: bytes) -> None:
        try:
            utime = getattr(SERVICES[channel].msg_type.decode(data), "utime", 0)
        except Exception:  # undecodable: the node counts it; the clock waits for a good one
            return
        if utime > 0:
            self._offset_utime = wall_utime() - utime

    def request_stop(self, *_: object) -> None:
        self._running = False

    def run(
        self, duration_s: float | None = None, *, until: Callable[[], bool] | None = None
    ) -> None:
        """Run until stopped by a signal, by `request_stop`, after `duration_s`, or once
        `until()` (checked after every wake-up) returns True."""
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self.request_stop)
        node = self.node
        t0 = time.monotonic()
        end = None if duration_s is None else t0 + duration_s
        timers = [(t0 + t.phase_utime * 1e-6, j, 0) for j, t in enumerate(node.tasks)]
        heapq.heapify(timers)
        fd = self.lc.fileno()
        self._running = True
        node.guarded(node.on_start, what="on_start")
        try:
            while self._running and (end is None or time.monotonic() < end):
                timeout = max(0.0, timers[0][0] - time.monotonic()) if timers else 0.1
                if end is not None:
                    timeout = min(timeout, max(0.0, end - time.monotonic()))
                readable, _, _ = select.select([fd], [], [], timeout)
                handled = 0
                while readable and handled < MAX_MESSAGES_PER_WAKE:
                    self.lc.handle()
                    handled += 1
                    readable, _, _ = select.select([fd], [], [], 0.0)
                now = time.monotonic()
                while timers and timers[0][0] <= now:
                    _, j, k = heapq.heappop(timers)
                    task = node.tasks[j]
                    node.guarded(task.fn, what=f"task {task.name}")
                    period = task.period_utime * 1e-6
                    start = t0 + task.phase_utime * 1e-6
                    k_next = k + 1
                    late = time.monotonic() - (start + k_next * period)
                    if late > 0:  # overrun: skip the calls we missed, keep the grid
                        skipped = int(late // period) + 1
                        self.overruns += skipped
                        k_next += skipped
                    heapq.heappush(timers, (start + k_next * period, j, k_next))
                if until is not None and until():
                    break
        finally:
            node.guarded(node.on_stop, what="on_stop")
            node.guarded(node.publish_status, NodeState.STOPPING, what="status")

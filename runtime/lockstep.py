"""Lockstep runtime: every node in one process on a simulated clock (architecture §6).

Periodic tasks fire in time order (ties broken by node order, then task order, so a run is
deterministic); every published message is still encoded and decoded and is delivered, in
publication order, before the clock advances. Nothing waits on the wall clock, so a mission
runs as fast as the nodes compute. The message stream can be recorded and written as a real
LCM event log, readable by `lcm-logplayer` and `lcm.EventLog`.
"""

from __future__ import annotations

import heapq
from collections import deque
from collections.abc import Callable, Iterable
from pathlib import Path

import lcm

from runtime.node import Node, NodeState


class LockstepRuntime:
    realtime = False  # a simulated clock: nodes budget their work in iterations, not seconds

    def __init__(self, nodes: Iterable[Node], *, start_utime: int = 0, record: bool = False):
        self.nodes = list(nodes)
        names = [n.name for n in self.nodes]
        if len(set(names)) != len(names):
            raise ValueError(f"node names must be unique, got {names}")
        self._now = start_utime
        self._queue: deque[tuple[str, bytes]] = deque()
        self._subscribers: dict[str, list[Node]] = {}
        self._timers: list[tuple[int, int, int, int]] = []  # (due, node index, task index, k)
        self.recorded: list[tuple[int, str, bytes]] | None = [] if record else None
        self.external_subscribers: dict[str, list[Callable[[str, bytes], None]]] = {}
        for i, node in enumerate(self.nodes):
            node.attach(self)
            for sub in node.subscriptions:
                subs = self._subscribers.setdefault(sub.channel, [])
                if node not in subs:
                    subs.append(node)
            for j, task in enumerate(node.tasks):
                heapq.heappush(self._timers, (start_utime + task.phase_utime, i, j, 0))
        self._started = False

    # --- Bus protocol ------------------------------------------------------------------
    def now_utime(self) -> int:
        return self._now

    def publish_bytes(self, channel: str, data: bytes) -> None:
        self._queue.append((channel, data))

    # --- driving -----------------------------------------------------------------------
    def listen(self, channel: str, fn: Callable[[str, bytes], None]) -> None:
        """Observe a channel from outside any node (tests, the mission monitor)."""
        self.external_subscribers.setdefault(channel, []).append(fn)

    def inject(self, channel: str, data: bytes) -> None:
        """Deliver raw bytes on `channel` now, as if a peer had published them."""
        self._queue.append((channel, data))
        self._deliver()

    def _deliver(self) -> None:
        while self._queue:
            channel, data = self._queue.popleft()
            if self.recorded is not None:
                self.recorded.append((self._now, channel, data))
            for fn in self.external_subscribers.get(channel, ()):
                fn(channel, data)
            for node in self._subscribers.get(channel, ()):
                node.dispatch(channel, data)

    def _start(self) -> None:
        if not self._started:
            self._started = True
            for node in self.nodes:
                node.guarded(node.on_start, what="on_start")
            self._deliver()

    def run_until(self, end_utime: int, stop: Callable[[], bool] | None = None) -> bool:
        """Advance the clock to `end_utime`; returns True if `stop()` ended the run early."""
        self._start()
        while self._timers and self._timers[0][0] <= end_utime:
            due, i, j, k = heapq.heappop(self._timers)
            self._now = due
            node = self.nodes[i]
            task = node.tasks[j]
            node.guarded(task.fn, what=f"task {task.name}")
            self._deliver()
            start = due - k * task.period_utime  # drift-free: the k-th call at start + k*T
            heapq.heappush(self._timers, (start + (k + 1) * task.period_utime, i, j, k + 1))
            if stop is not None and stop():
                return True
        self._now = max(self._now, end_utime)
        return False

    def run_for(self, seconds: float, stop: Callable[[], bool] | None = None) -> bool:
        return self.run_until(self._now + round(seconds * 1e6), stop)

    def stop(self) -> None:
        for node in self.nodes:
            node.guarded(node.on_stop, what="on_stop")
            node.guarded(node.publish_status, NodeState.STOPPING, what="status")
        self._deliver()

    def write_log(self, path: str | Path) -> None:
        """Write the recorded messages as an LCM event log (utime = simulated time)."""
        if self.recorded is None:
            raise RuntimeError("construct the runtime with record=True to write a log")
        log = lcm.EventLog(str(path), "w", overwrite=True)
        for utime, channel, data in self.recorded:
            log.write_event(utime, channel, data)
        log.close()

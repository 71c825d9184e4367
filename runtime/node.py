"""The `Node` abstraction (architecture §6): a node declares typed subscriptions and periodic
tasks in its constructor; a runtime drives it.

Two runtimes exist: `runtime.process.ProcessRuntime` (one node per OS process, real LCM,
wall clock) and `runtime.lockstep.LockstepRuntime` (all nodes in one process on a
simulated clock). Nodes never read the wall clock themselves; they call `self.now_utime()`, so
the same node is deterministic in lockstep and real-time on LCM. `self.realtime` says which:
work budgets that may be wall-clock deadlines in real time must be iteration counts in
lockstep, where a solve takes no simulated time and the machine's load must not matter.

Message decoding, the non-finite check, counters and the heartbeat live here, so that both
runtimes treat bad input identically: a message that fails to decode or carries NaN/inf is
counted and dropped, a handler that raises is counted, and the node keeps running.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from lcmtypes.process_status_lcmt import process_status_lcmt
from runtime.health import ChannelHealth
from runtime.services import service, status_channel

STATUS_RATE_HZ = 1.0


class NodeState:
    """Values of `process_status_lcmt.state`."""

    STARTING = 0
    RUNNING = 1
    DEGRADED = 2
    ERROR = 3
    STOPPING = 4
    NAMES = ("starting", "running", "degraded", "error", "stopping")


class Bus(Protocol):
    """What a runtime offers a node: a clock, a way to send encoded messages, and whether the
    clock is the wall clock (True: multi-process, real time) or simulated (False: lockstep)."""

    realtime: bool

    def now_utime(self) -> int: ...

    def publish_bytes(self, channel: str, data: bytes) -> None: ...


@dataclass
class Subscription:
    channel: str
    handler: Callable[[Any], None]
    msg_type: type
    allow_nonfinite: bool = False


@dataclass
class PeriodicTask:
    name: str
    period_utime: int
    fn: Callable[[], None]
    phase_utime: int = 0


def has_nonfinite(msg: Any) -> bool:
    """True if any numeric field of a decoded LCM message is NaN or infinite."""
    for name in msg.__slots__:
        value = getattr(msg, name)
        if isinstance(value, float):
            if not math.isfinite(value):
                return True
        elif isinstance(value, list | tuple) and value and not isinstance(value[0], bytes | str):
            if isinstance(value[0], list | tuple):
                if not np.isfinite(np.asarray(value, dtype=float)).all():
                    return True
            elif isinstance(value[0], float) and not np.isfinite(np.asarray(value)).all():
                return True
    return False


class Node:
    """Base class of every process's logic. Subclasses call `subscribe` and `every` in
    `__init__`, publish with `publish`, and read time with `now_utime`."""

    #: The periodic task whose measured rate is reported as the node's loop rate.
    main_task: str | None = None

    def __init__(self, name: str) -> None:
        self.name = name
        self.subscriptions: list[Subscription] = []
        self.tasks: list[PeriodicTask] = []
        self.health: dict[str, ChannelHealth] = {}
        self.decode_errors = 0
        self.nonfinite_drops = 0
        self.handler_errors = 0
        self.last_error = ""
        self._bus: Bus | None = None
        self._main_times: list[int] = []
        self.every(STATUS_RATE_HZ, self.publish_status, name="status")

    # --- declaration -------------------------------------------------------------------
    def subscribe(
        self, channel: str, handler: Callable[[Any], None], *, allow_nonfinite: bool = False
    ) -> None:
        svc = service(channel)
        self.subscriptions.append(Subscription(channel, handler, svc.msg_type, allow_nonfinite))
        self.health[channel] = ChannelHealth(svc)

    def every(
        self, rate_hz: float, fn: Callable[[], None], *, name: str | None = None, phase_s: float = 0
    ) -> None:
        if rate_hz <= 0:
            raise ValueError(f"{self.name}: task rate must be positive, got {rate_hz}")
        self.tasks.append(
            PeriodicTask(
                name or fn.__name__,
                round(1e6 / rate_hz),
                self._timed(name or fn.__name__, fn),
                round(phase_s * 1e6),
            )
        )

    def _timed(self, name: str, fn: Callable[[], None]) -> Callable[[], None]:
        if name != self.main_task:
            return fn

        def run() -> None:
            self._main_times.append(self.now_utime())
            del self._main_times[:-50]
            fn()

        return run

    # --- runtime hooks -----------------------------------------------------------------
    def attach(self, bus: Bus) -> None:
        self._bus = bus

    def on_start(self) -> None:
        """Called once by the runtime before the first task or message."""

    def on_stop(self) -> None:
        """Called once by the runtime when it stops (also on Ctrl-C / SIGTERM)."""

    def dispatch(self, channel: str, data: bytes) -> None:
        """Decode `data` for the subscriptions on `channel` and call their handlers."""
        for sub in self.subscriptions:
            if sub.channel != channel:
                continue
            try:
                msg = sub.msg_type.decode(data)
            except Exception as exc:  # any malformed payload: count it, keep running
                self.decode_errors += 1
                self.last_error = f"decode {channel}: {exc}"
                continue
            if not sub.allow_nonfinite and has_nonfinite(msg):
                self.nonfinite_drops += 1
                self.last_error = f"non-finite field on {channel}"
                continue
            self.health[channel].on_message(self.now_utime(), bool(getattr(msg, "valid", True)))
            self.guarded(sub.handler, msg, what=f"handler {channel}")

    def guarded(self, fn: Callable[..., None], *args: Any, what: str) -> None:
        """Run `fn`, counting and recording an exception instead of dying of it."""
        try:
            fn(*args)
        except Exception as exc:
            self.handler_errors += 1
            self.last_error = f"{what}: {type(exc).__name__}: {exc}"

    # --- services to subclasses --------------------------------------------------------
    def now_utime(self) -> int:
        if self._bus is None:
            raise RuntimeError(f"node {self.name} is not attached to a runtime")
        return self._bus.now_utime()

    @property
    def realtime(self) -> bool:
        """True when the node runs against the wall clock (`ProcessRuntime`); False in lockstep
        and before it is attached, so budgets default to the deterministic kind."""
        return self._bus is not None and self._bus.realtime

    def now(self) -> float:
        """Current time in seconds on the runtime's clock."""
        return self.now_utime() * 1e-6

    def publish(self, channel: str, msg: Any) -> None:
        svc = service(channel)
        if not isinstance(msg, svc.msg_type):
            raise TypeError(f"{channel} carries {svc.msg_type.__name__}, not {type(msg).__name__}")
        if self._bus is None:
            raise RuntimeError(f"node {self.name} is not attached to a runtime")
        self._bus.publish_bytes(channel, msg.encode())

    def loop_rate_hz(self) -> float:
        t = self._main_times
        if len(t) < 2 or t[-1] == t[0]:
            return 0.0
        return (len(t) - 1) / ((t[-1] - t[0]) * 1e-6)

    def state(self) -> int:
        """Node-specific health; subclasses refine it (e.g. localization lost -> DEGRADED)."""
        return NodeState.RUNNING

    def status_detail(self) -> dict:
        """Node-specific figures for the heartbeat's JSON `detail`."""
        return {}

    def publish_status(self, state: int | None = None) -> None:
        msg = process_status_lcmt()
        msg.utime = self.now_utime()
        msg.name = self.name
        msg.state = self.state() if state is None else state
        msg.loop_rate = self.loop_rate_hz()
        msg.last_error = self.last_error[:500]
        msg.decode_errors = self.decode_errors
        msg.nonfinite_drops = self.nonfinite_drops
        msg.handler_errors = self.handler_errors
        msg.detail = json.dumps(self.status_detail(), default=float)
        self.publish(status_channel(self.name), msg)


def wall_utime() -> int:
    """Wall-clock time in microseconds, the LCM `utime` convention on a real robot."""
    return time.time_ns() // 1000

"""Helpers of the driver tests: start a driver process on the test's private LCM bus and
collect what it publishes."""

from __future__ import annotations

import contextlib
import json
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import lcm

from runtime.services import service
from tests.conftest import ROOT


@dataclass
class Bus:
    """Everything heard on some channels, decoded with the service table's types."""

    url: str
    channels: tuple[str, ...]
    heard: dict[str, list] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.lc = lcm.LCM(self.url)
        for ch in self.channels:
            self.heard[ch] = []
            self.lc.subscribe(ch, self._on)

    def _on(self, channel: str, data: bytes) -> None:
        self.heard[channel].append(service(channel).msg_type.decode(data))

    def pump(self, seconds: float, until: Callable[[], bool] | None = None) -> bool:
        """Handle messages for `seconds`, or until `until()` holds (returns whether it did)."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.lc.handle_timeout(20)
            if until is not None and until():
                return True
        return until is None

    def status(self, name: str) -> tuple[int, str, dict]:
        """The last heartbeat of driver `name`: state, last error, detail."""
        msg = self.heard[f"status_{name}"][-1]
        return msg.state, msg.last_error, json.loads(msg.detail)


def start_driver(module: str, *args: str, url: str) -> subprocess.Popen:
    cmd = [sys.executable, "-m", module, *args, "--lcm-url", url]
    return subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def wait(proc: subprocess.Popen, timeout: float) -> subprocess.Popen:
    """`proc`, after it exited or `timeout` passed."""
    with contextlib.suppress(subprocess.TimeoutExpired):
        proc.wait(timeout)
    return proc


def stop(proc: subprocess.Popen) -> tuple[int, str, str]:
    if proc.poll() is None:
        proc.terminate()
    try:
        out, err = proc.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
    return proc.returncode, out.decode(), err.decode()

"""The process table: every process of the stack, once (openpilot's process config). The
launcher only reconciles "what should run" against "what runs"."""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass

from drivers.config import DRIVER_NAMES
from runtime.lcm_tools import lcm_tool, with_receive_buffer
from runtime.services import SERVICES


@dataclass(frozen=True)
class LaunchOptions:
    scenario: str
    seed: int
    lcm_url: str
    log_path: str
    real_robot: bool = False
    hardware: str = ""  # the hardware YAML of the real robot's drivers (`drivers.config`)
    drivers: tuple[str, ...] = ()  # the drivers it configures


@dataclass(frozen=True)
class ProcessSpec:
    name: str
    argv: Callable[[LaunchOptions], list[str]]
    should_run: Callable[[LaunchOptions], bool]
    #: A crashed or hung process is restarted (apps.supervisor); if not, the mission fails.
    restartable: bool = True
    #: It publishes `status_<name>` (its hang is a silent heartbeat); else the logger's file.
    heartbeat: bool = True
    #: SCHED_FIFO priority where the OS allows it (0 = normal scheduling). Control's 100 Hz
    #: tick meets its 2 ms p99 jitter target on a loaded 2-core machine only with it.
    realtime_priority: int = 0
    #: Wait this long before stopping it, so it still hears the others' last messages [s].
    drain_s: float = 0.0


def _node(module: str) -> Callable[[LaunchOptions], list[str]]:
    def argv(o: LaunchOptions) -> list[str]:
        return [sys.executable, "-m", module, "--scenario", o.scenario, "--seed", str(o.seed),
                "--lcm-url", o.lcm_url]  # fmt: skip

    return argv


def _logger(o: LaunchOptions) -> list[str]:
    logged = "|".join(sorted(c for c, s in SERVICES.items() if s.logged))
    url = with_receive_buffer(o.lcm_url)
    return [lcm_tool("lcm-logger"), "-q", "-f", f"--lcm-url={url}", "-c", f"^({logged})$",
            o.log_path]  # fmt: skip


def _driver(name: str) -> Callable[[LaunchOptions], list[str]]:
    def argv(o: LaunchOptions) -> list[str]:
        return [sys.executable, "-m", f"apps.{name}", "--hardware", o.hardware,
                "--lcm-url", o.lcm_url]  # fmt: skip

    return argv


def _configured(name: str) -> Callable[[LaunchOptions], bool]:
    return lambda o: o.real_robot and name in o.drivers


def _always(_: LaunchOptions) -> bool:
    return True


def _simulated(o: LaunchOptions) -> bool:
    return not o.real_robot


#: Start order matters: the logger first (no message is lost), the sim (or, on the real robot,
#: the sensor drivers the hardware file names) before its readers.
PROCESSES: tuple[ProcessSpec, ...] = (
    ProcessSpec("logger", _logger, _always, heartbeat=False, drain_s=0.5),
    # The sim is the robot and the world: a restart would be a different world.
    ProcessSpec("sim", _node("apps.sim"), _simulated, restartable=False),
    *(ProcessSpec(name, _driver(name), _configured(name)) for name in DRIVER_NAMES),
    ProcessSpec("perception", _node("apps.perception"), _always),
    ProcessSpec("planning", _node("apps.planning"), _always),
    ProcessSpec("control", _node("apps.control"), _always, realtime_priority=20),
)

#: What a real Mini Cheetah and its sensor drivers must publish when the sim is not started.
ROBOT_CHANNELS = ("state_estimator", "lidar_scan", "depth_image", "leash_tension", "gimbal_state")

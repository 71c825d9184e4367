"""The launcher's process table: how to start each process of the stack table
(`domain.stack`) and the logger, and when (openpilot's process config). The launcher only
reconciles "what should run" against "what runs"."""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass

from domain.stack import DRIVER, NODE, SIM, StackProcess, processes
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
    restartable: bool = True  # see domain.stack.StackProcess
    #: It publishes `status_<name>` (its hang is a silent heartbeat); else the logger's file.
    heartbeat: bool = True
    realtime_priority: int = 0  # see domain.stack.StackProcess
    own_cpu: bool = False  # see domain.stack.StackProcess
    #: Wait this long before stopping it, so it still hears the others' last messages [s].
    drain_s: float = 0.0


def _node(p: StackProcess) -> Callable[[LaunchOptions], list[str]]:
    def argv(o: LaunchOptions) -> list[str]:
        return [sys.executable, "-m", p.entry, "--scenario", o.scenario, "--seed", str(o.seed),
                "--lcm-url", o.lcm_url]  # fmt: skip

    return argv


def _logger(o: LaunchOptions) -> list[str]:
    logged = "|".join(sorted(c for c, s in SERVICES.items() if s.logged))
    url = with_receive_buffer(o.lcm_url)
    return [lcm_tool("lcm-logger"), "-q", "-f", f"--lcm-url={url}", "-c", f"^({logged})$",
            o.log_path]  # fmt: skip


def _driver(p: StackProcess) -> Callable[[LaunchOptions], list[str]]:
    def argv(o: LaunchOptions) -> list[str]:
        return [sys.executable, "-m", p.entry, "--hardware", o.hardware,
                "--lcm-url", o.lcm_url]  # fmt: skip

    return argv


def _configured(name: str) -> Callable[[LaunchOptions], bool]:
    return lambda o: o.real_robot and name in o.drivers


def _always(_: LaunchOptions) -> bool:
    return True


def _simulated(o: LaunchOptions) -> bool:
    return not o.real_robot


def _spec(p: StackProcess) -> ProcessSpec:
    """How the launcher starts a process of the stack table, and when."""
    if p.kind == DRIVER:
        argv, should_run = _driver(p), _configured(p.name)
    else:
        argv, should_run = _node(p), _simulated if p.kind == SIM else _always
    return ProcessSpec(
        p.name, argv, should_run, p.restartable, True, p.realtime_priority, p.own_cpu
    )


#: Start order matters: the logger first (no message is lost), the sim (or, on the real robot,
#: the sensor drivers the hardware file names) before its readers. The launcher runs itself.
PROCESSES: tuple[ProcessSpec, ...] = (
    ProcessSpec("logger", _logger, _always, heartbeat=False, drain_s=0.5),
    *(_spec(p) for p in processes(SIM)),
    *(_spec(p) for p in processes(DRIVER)),
    *(_spec(p) for p in processes(NODE)),
)

#: What a real Mini Cheetah and its sensor drivers must publish when the sim is not started.
ROBOT_CHANNELS = ("state_estimator", "lidar_scan", "depth_image", "leash_tension", "gimbal_state")

"""Supervision of the stack's child processes (the launcher's, issue 12).

Every child is watched for its exit (polled at the launcher's watch rate, so a crash is seen
within a few ms) and for a hang: a node's heartbeat (`status_<name>`, 1 Hz) silent for
`hang_s`, or the logger's file not growing for as long. A crashed or hung process is killed
if need be and restarted after a backoff, up to `max_restarts`; one that is not restartable
(the sim: it *is* the robot and the world) or that keeps failing gives up, and the mission
fails with the reason. The supervisor only records and reports; holding the robot while
something is missing and resuming once the stack is healthy are the launcher's
(`apps.launch`).

Children are started in their own session, so a Ctrl-C in the terminal reaches the launcher
alone (which stops them in order, e-stop first, logger last), and with a parent-death signal,
so none outlives a launcher that is killed.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import subprocess
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from apps.processes import LaunchOptions, ProcessSpec
from runtime.cli import USER_ERROR_EXIT

#: Each process is single-threaded by design; math libraries' worker threads (which busy-wait
#: between calls) would otherwise compete for the few cores with the other processes.
SINGLE_THREADED = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
STOP_GRACE_S = 5.0  # SIGTERM, then SIGKILL after this long
#: The stack's niceness: on the robot's computer the guide comes before any other work, so a
#: busy background job cannot starve the MPC's deadlines or delay the hold (control also asks
#: for SCHED_FIFO). Needs the privilege (root or CAP_SYS_NICE); without it nothing changes.
STACK_NICE = -10
_PR_SET_PDEATHSIG = 1  # linux/prctl.h
_PF_EXITING = 0x4  # linux/sched.h: the task is in do_exit


@dataclass(frozen=True)
class RestartPolicy:
    hang_s: float = 3.0  # heartbeat (or log growth) silent this long = hung [s]
    first_heartbeat_s: float = 90.0  # a (re)started node must say hello within this [s]
    max_restarts: int = 3  # per process and mission; one more failure gives up
    backoff_s: float = 0.5  # the first restart's delay, doubled for each further one [s]
    max_backoff_s: float = 8.0


@dataclass
class Child:
    spec: ProcessSpec
    opts: LaunchOptions
    proc: subprocess.Popen
    started: float  # monotonic [s]
    restarts: int = 0
    heartbeat: float | None = None  # monotonic time of the last heartbeat since (re)start
    heartbeat_state: int = -1
    log_size: int = -1  # the logger's file size at `log_grew`
    log_grew: float = 0.0
    restart_at: float | None = None  # a restart is due at this monotonic time
    failure: str = ""  # why it is down
    stat_fd: int = -1  # /proc/PID/stat of the current process, opened on first use


@dataclass
class Supervisor:
    """The children, their faults and restarts. `opts_for_restart(name, n)` gives the options
    a process restarts with (the launcher's: a prior pose, a new log part)."""

    run_dir: Path
    opts_for_restart: Callable[[str, int], LaunchOptions]
    policy: RestartPolicy = field(default_factory=RestartPolicy)
    on_event: Callable[[dict], None] = print
    children: dict[str, Child] = field(default_factory=dict)
    events: list[dict] = field(default_factory=list)
    gave_up: str = ""  # the reason the mission cannot go on, once a process gave up
    own_cpu: int | None = None  # the CPU kept for the processes that want one (`reserve_cpu`)
    _t0: float = field(default_factory=time.monotonic)

    # --- starting and stopping ---------------------------------------------------------------
    def start(self, spec: ProcessSpec, opts: LaunchOptions) -> None:
        proc = _popen(spec, opts, self.run_dir, 0, self._cpu(spec))
        self.children[spec.name] = Child(spec, opts, proc, _now())
        self.children[spec.name].log_grew = _now()

    def _cpu(self, spec: ProcessSpec) -> int | None:
        return self.own_cpu if spec.own_cpu else None

    def stop_all(self) -> None:
        """In reverse start order (control first, the logger last, so nothing is lost)."""
        try:
            for child in reversed(list(self.children.values())):
                time.sleep(child.spec.drain_s)
                _terminate(child.proc, child.spec.name)
        finally:  # whatever happened above, no child outlives the launcher
            for child in self.children.values():
                _close_stat(child)
                if child.proc.poll() is None:
                    child.proc.kill()
                    child.proc.wait()

    # --- what the launcher tells it ----------------------------------------------------------
    def on_heartbeat(self, name: str, state: int) -> None:
        child = self.children.get(name)
        if child is not None and child.restart_at is None and child.proc.poll() is None:
            child.heartbeat, child.heartbeat_state = _now(), state

    # --- the watch -----------------------------------------------------------------------------
    def check(self) -> None:
        """Detect exits and hangs, and carry out restarts that are due."""
        now = _now()
        for child in self.children.values():
            if child.restart_at is not None:
                if now >= child.restart_at:
                    self._restart(child, now)
                continue
            if self.gave_up:
                continue
            code = child.proc.poll()
            if code == USER_ERROR_EXIT:  # its configuration is wrong: a restart cannot help
                log = _log_path(self.run_dir, child.spec.name, child.restarts)
                self._fail(child, "crashed", f"{child.spec.name}: {_last_line(log)}", now,
                           restart=False)  # fmt: skip
                continue
            if code is not None:
                self._fail(child, "crashed", f"{child.spec.name} exited with code {code}", now)
                continue
            silent = self._silence(child, now)
            if silent is not None:
                with contextlib.suppress(ProcessLookupError):
                    child.proc.kill()  # a stopped (SIGSTOP) process dies of SIGKILL too
                child.proc.wait()
                self._fail(child, "hung", silent, now)

    def _silence(self, child: Child, now: float) -> str | None:
        p, name = self.policy, child.spec.name
        if child.spec.heartbeat:
            if child.heartbeat is None:
                waited = now - child.started
                if waited > p.first_heartbeat_s:
                    return f"{name} sent no heartbeat in {waited:.0f} s after starting"
                return None
            if now - child.heartbeat > p.hang_s:
                return f"{name} heartbeat silent for {now - child.heartbeat:.1f} s"
            return None
        size = _size(Path(child.opts.log_path))
        if size != child.log_size:
            child.log_size, child.log_grew = size, now
        elif now - child.log_grew > p.hang_s:
            silent = now - child.log_grew
            return f"{name}: {Path(child.opts.log_path).name} not growing for {silent:.1f} s"
        return None

    def _fail(
        self, child: Child, kind: str, detail: str, now: float, *, restart: bool = True
    ) -> None:
        child.failure = detail
        self.record(kind, child.spec.name, detail)
        p = self.policy
        if not restart:
            self.gave_up = f"{detail} (a configuration error: not restarted)"
        elif not child.spec.restartable:
            self.gave_up = f"{detail}; {child.spec.name} is not restarted"
        elif child.restarts >= p.max_restarts:
            self.gave_up = f"{detail}; it failed {child.restarts + 1} times, giving up"
        if self.gave_up:
            self.record("gave_up", child.spec.name, self.gave_up)
            return
        delay = min(p.backoff_s * 2**child.restarts, p.max_backoff_s)
        child.restart_at = now + delay
        self.record("restarting", child.spec.name, f"restart {child.restarts + 1} in {delay:.1f} s")

    def _restart(self, child: Child, now: float) -> None:
        n = child.restarts + 1
        _close_stat(child)
        opts = self.opts_for_restart(child.spec.name, n)
        child.proc = _popen(child.spec, opts, self.run_dir, n, self._cpu(child.spec))
        child.opts, child.restarts, child.started = opts, n, now
        child.heartbeat, child.heartbeat_state, child.restart_at = None, -1, None
        child.log_size, child.log_grew = -1, now
        self.record("restarted", child.spec.name, f"pid {child.proc.pid} (restart {n})")

    # --- state -------------------------------------------------------------------------------
    def missing(self) -> list[str]:
        """Children that are down, dying, restarting or not yet heard from since their
        (re)start. A dying child counts at once: the kernel takes tens of ms to tear down a
        killed process of this size before its exit can be waited for (`check` records the
        exit then), and the robot must not walk on for that long."""
        out = []
        for name, c in self.children.items():
            heard = (not c.spec.heartbeat and c.log_size > 0) or c.heartbeat is not None
            if c.restart_at is not None or not heard or _exiting(c):
                out.append(name)
        return out

    def record(self, kind: str, process: str, detail: str) -> None:
        event = {"t_s": round(_now() - self._t0, 3), "kind": kind, "process": process,
                 "detail": detail, "wall_utime": time.time_ns() // 1000}  # fmt: skip
        self.events.append(event)
        self.on_event(event)

    def summary(self) -> dict:
        return {
            name: {"pid": c.proc.pid, "alive": c.proc.poll() is None, "restarts": c.restarts}
            for name, c in self.children.items()
        }


def _now() -> float:
    return time.monotonic()


def _exiting(child: Child) -> bool:
    """True once the child has exited or is exiting: its task flags carry PF_EXITING from the
    moment the kernel starts to tear it down (/proc/PID/stat, field 9), well before it is a
    zombie that `poll` sees. The stat file stays open: a re-read costs ~15 us."""
    if child.proc.poll() is not None:
        return True
    try:
        if child.stat_fd < 0:
            child.stat_fd = os.open(f"/proc/{child.proc.pid}/stat", os.O_RDONLY)
        fields = os.pread(child.stat_fd, 1024, 0).rsplit(b")", 1)[1].split()
    except OSError:  # gone (ProcessLookupError) or not readable: poll decides
        return child.proc.poll() is not None
    return fields[0] in (b"Z", b"X") or bool(int(fields[6]) & _PF_EXITING)


def _close_stat(child: Child) -> None:
    if child.stat_fd >= 0:
        os.close(child.stat_fd)
        child.stat_fd = -1


def _size(path: Path) -> int:
    try:
        return path.stat().st_size
    except OSError:
        return -1


def _terminate(proc: subprocess.Popen, name: str) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(STOP_GRACE_S)
        except subprocess.TimeoutExpired:
            print(f"\n{name} ignored SIGTERM; killing it", flush=True)
            proc.kill()
            proc.wait()


def raise_stack_priority() -> int:
    """Give this launcher, and so every child it starts, STACK_NICE if it may; returns the
    niceness it runs at."""
    with contextlib.suppress(OSError):  # PermissionError included
        if os.getpriority(os.PRIO_PROCESS, 0) > STACK_NICE:
            os.setpriority(os.PRIO_PROCESS, 0, STACK_NICE)
    return os.getpriority(os.PRIO_PROCESS, 0)


def reserve_cpu() -> int | None:
    """Keep the last CPU this launcher may run on for the processes that want one of their own
    (`own_cpu`), and move the launcher, and so every other child it starts, to the others.
    None, and nothing changes, where it may run on one CPU only."""
    cpus = sorted(os.sched_getaffinity(0))
    if len(cpus) < 2:
        return None
    os.sched_setaffinity(0, cpus[:-1])
    return cpus[-1]


def child_setup(priority: int, cpu: int | None = None) -> Callable[[], None]:
    """In the child before exec: die with the launcher, ask for SCHED_FIFO if wanted (without
    the privilege it keeps normal scheduling) and move to its own `cpu` if one is given."""
    parent = os.getpid()

    def apply() -> None:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
        if os.getppid() != parent:  # the launcher died before prctl took effect
            os._exit(1)
        if priority > 0:
            with contextlib.suppress(OSError):  # PermissionError included
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        if cpu is not None:
            os.sched_setaffinity(0, {cpu})

    return apply


def _log_path(run_dir: Path, name: str, restart: int) -> Path:
    return run_dir / (f"{name}.{restart}.log" if restart else f"{name}.log")


def _last_line(path: Path) -> str:
    """The last line a child wrote: a driver's one-line error says what is wrong."""
    try:
        lines = path.read_text(errors="replace").strip().splitlines()
    except OSError:
        return "exited with code 2 (no output)"
    return lines[-1] if lines else "exited with code 2 (no output)"


def _popen(
    spec: ProcessSpec, opts: LaunchOptions, run_dir: Path, restart: int, cpu: int | None
) -> subprocess.Popen:
    out = open(_log_path(run_dir, spec.name, restart), "wb")  # noqa: SIM115  (closed with it)
    return subprocess.Popen(
        spec.argv(opts),
        stdout=out,
        stderr=subprocess.STDOUT,
        stdin=subprocess.DEVNULL,
        start_new_session=True,  # a terminal Ctrl-C reaches the launcher only
        preexec_fn=child_setup(spec.realtime_priority, cpu),
        env={**os.environ, **SINGLE_THREADED},
    )

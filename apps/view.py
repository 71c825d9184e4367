"""`python -m apps.view RUN_DIR_OR_LOG` / `python -m apps.view --live [--lcm-url URL]`: the run
in a browser page (the Rerun web viewer, served from the `viewer` extra's wheel; works offline).

Replay loads a whole log onto the page's timeline (scrub it; the page follows the newest time
until you do). Live, the view is an LCM subscriber like any other: a separate process at low
CPU priority, which the stack never waits for (`make run-robot VIEW=1`, `--view` of
`apps.launch` and `apps.run_lockstep`). The URL of the page is printed on start; the page stays
up until Ctrl-C.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import select
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from urllib.parse import quote

import lcm

from domain.model import ModelParams
from domain.occupancy_map import OccupancyGrid
from domain.scenario import Scenario
from evaluation.mission_log import iter_events
from evaluation.run_folder import log_path_of
from runtime.cli import UserError, parser, run_main
from runtime.lcm_tools import DEFAULT_LCM_URL, with_receive_buffer
from runtime.lockstep import LockstepRuntime
from runtime.services import SERVICES
from viz.scene import DRAWN_CHANNELS, Thinning

WEB_PORT, GRPC_PORT = 9090, 9876  # Rerun's own defaults
#: The live view's nice value: the kernel gives the stack's processes the CPU first.
VIEW_NICENESS = 10
READY_TIMEOUT_S = 90.0  # importing the SDK and starting its servers, on a loaded machine
SERVER_MEMORY = "2GiB"  # what the page's server keeps for a browser that connects late
PR_SET_PDEATHSIG = 1  # prctl option (linux/prctl.h)


def free_port(preferred: int) -> int:
    """`preferred` if nothing listens there, else a port the OS picks."""
    for port in (preferred, 0):
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            try:
                s.bind(("127.0.0.1", port))
            except OSError:
                continue
            return s.getsockname()[1]
    raise OSError("no free TCP port")


def page_url(web_port: int, grpc_port: int) -> str:
    grpc = f"rerun+http://127.0.0.1:{grpc_port}/proxy"
    return f"http://127.0.0.1:{web_port}/?url={quote(grpc, safe='')}"


def viewer_available() -> bool:
    try:
        import rerun  # noqa: F401
    except ImportError:
        return False
    return True


VIEWER_MISSING = (
    "the browser view needs the optional `viewer` extra: "
    ".venv/bin/pip install -e '.[viewer]' (make run-robot VIEW=1 installs it)"
)


# --- the view process ---------------------------------------------------------------------
class _Stop:
    def __init__(self) -> None:
        self.requested = False
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self.request)

    def request(self, *_: object) -> None:
        self.requested = True

    def wait(self) -> None:
        while not self.requested:
            time.sleep(0.2)


def _serve(params: ModelParams, grid: OccupancyGrid | None, web_port: int, grpc_port: int):
    import rerun as rr

    from viz.rerun_view import RerunView, blueprint

    rec = rr.RecordingStream("guide_dog")
    rec.serve_grpc(
        grpc_port=grpc_port,
        default_blueprint=blueprint(grid.extent if grid is not None else None),
        server_memory_limit=SERVER_MEMORY,
    )
    rr.serve_web_viewer(web_port=web_port, open_browser=False, connect_to=None)
    print(f"view: {page_url(web_port, grpc_port)}", flush=True)
    return RerunView(rec, params)


def _replay(view, log_path: Path) -> int:
    drawn = set(DRAWN_CHANNELS)
    n = 0
    for event in iter_events(log_path):
        if event.channel not in drawn:
            continue
        try:
            msg = SERVICES[event.channel].msg_type.decode(event.data)
        except Exception:  # a corrupt event: skip it
            continue
        n += view.handle(event.channel, msg)
    view.rec.flush()
    return n


def _live(view, lcm_url: str, stop: _Stop) -> None:
    lc = lcm.LCM(with_receive_buffer(lcm_url))

    def on_message(channel: str, data: bytes) -> None:
        with contextlib.suppress(Exception):  # a malformed message is not the view's problem
            view.handle(channel, SERVICES[channel].msg_type.decode(data))

    for channel in DRAWN_CHANNELS:
        lc.subscribe(channel, on_message)
    fd = lc.fileno()
    while not stop.requested:  # select resumes after a signal's handler ran (PEP 475)
        readable, _, _ = select.select([fd], [], [], 0.2)
        if readable:
            lc.handle()


def main(argv: Sequence[str] | None) -> int:
    ap = parser("apps.view", __doc__.splitlines()[0])
    ap.add_argument("run", nargs="?", help="a run folder (with run.lcmlog) or an LCM log file")
    ap.add_argument("--live", action="store_true", help="subscribe to a running stack instead")
    ap.add_argument("--lcm-url", default=DEFAULT_LCM_URL, help="LCM URL for --live [%(default)s]")
    ap.add_argument("--scenario", help="scenario YAML: footprint sizes and the map (optional)")
    ap.add_argument(
        "--web-port",
        type=int,
        default=WEB_PORT,
        help="page port, another if it is taken [%(default)s]",
    )
    ap.add_argument("--grpc-port", type=int, default=GRPC_PORT,
                    help="data port, another if it is taken [%(default)s]")  # fmt: skip
    args = ap.parse_args(argv)
    if args.live == (args.run is not None):
        raise UserError("give either a run folder / log to replay, or --live")
    log_path = log_path_of(args.run) if args.run else None
    if not viewer_available():
        raise UserError(VIEWER_MISSING)
    params, grid = ModelParams(), None
    if args.scenario:
        scenario = Scenario.load(args.scenario)
        params, grid = scenario.model, OccupancyGrid.load(scenario.map_path)
    if args.live:
        os.nice(VIEW_NICENESS)  # before the SDK starts its threads, so they inherit it
    stop = _Stop()
    view = _serve(params, grid, free_port(args.web_port), free_port(args.grpc_port))
    if log_path is not None:
        n = _replay(view, log_path)
        print(f"replayed {n} messages of {log_path}; Ctrl-C closes the view", flush=True)
        stop.wait()
    else:
        _live(view, args.lcm_url, stop)
    return 0


# --- starting it from a launcher ------------------------------------------------------------
def start_view_process(
    lcm_url: str, scenario_path: Path, log_file: Path
) -> tuple[subprocess.Popen, str]:
    """`apps.view --live` as a child (its output in `log_file`); returns it and the page's URL
    once the page answers. The child is the caller's to stop (`stop_view_process`)."""
    if not viewer_available():
        raise UserError(VIEWER_MISSING)
    web, grpc = free_port(WEB_PORT), free_port(GRPC_PORT)
    out = open(log_file, "wb")  # noqa: SIM115  (closed with the process)
    proc = subprocess.Popen(
        [sys.executable, "-m", "apps.view", "--live", "--lcm-url", lcm_url,
         "--scenario", str(scenario_path), "--web-port", str(web), "--grpc-port", str(grpc)],
        stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
        preexec_fn=_die_with_parent if sys.platform == "linux" else None,
    )  # fmt: skip
    deadline = time.monotonic() + READY_TIMEOUT_S
    while time.monotonic() < deadline and proc.poll() is None:
        with socket.socket() as s, contextlib.suppress(OSError):
            s.settimeout(0.5)
            s.connect(("127.0.0.1", web))
            return proc, page_url(web, grpc)
        time.sleep(0.3)
    stop_view_process(proc)
    raise UserError(f"the view did not start (see {log_file})")


def forward_lockstep(runtime: LockstepRuntime, lcm_url: str) -> None:
    """Publish what a lockstep run delivers on the drawn channels to real LCM, where a live view
    listens, thinned as the view thins them (on the simulated clock): a run faster than real
    time would otherwise overflow the view's socket with frames it never draws. Only
    publishes: the run itself is unchanged (and stays deterministic)."""
    lc = lcm.LCM(lcm_url)
    thinning = Thinning()

    def forward(channel: str, data: bytes) -> None:
        if thinning.due(channel, runtime.now_utime()):
            lc.publish(channel, data)

    for channel in DRAWN_CHANNELS:
        runtime.listen(channel, forward)


def _die_with_parent() -> None:
    """In the view's child process: the kernel sends it SIGTERM when its launcher dies, however
    the launcher dies (Linux `PR_SET_PDEATHSIG`), so no view outlives its run."""
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


def stop_view_process(proc: subprocess.Popen, grace_s: float = 5.0) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(grace_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def keep_view_open(proc: subprocess.Popen, url: str) -> None:
    """After a mission: leave the page up until the user presses Ctrl-C (or the view ends)."""
    print(f"the view stays open at {url}; Ctrl-C closes it", file=sys.stderr, flush=True)
    try:
        proc.wait()
    except KeyboardInterrupt:
        pass
    finally:
        stop_view_process(proc)


if __name__ == "__main__":
    run_main(main)

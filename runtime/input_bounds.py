"""Range checks of well-formed input messages (issue 12): a message whose fields decode and are
finite can still carry values no producer of the stack can send (a leash longer than the leash,
a mode that is neither slack nor taut, a tension past the load cell's full scale, a goal that is
reached from anywhere, a map too coarse to show a door). A node subscribes with one of these
checks (`Node.subscribe(check=...)`); a message that fails it is dropped before its handler,
counted in the heartbeat (`process_status_lcmt.out_of_range_drops`) and named in `last_error`,
like a malformed one.

The bounds come from the model (`ModelParams`) and from the sensors' specifications below, so
there is one definition of each. Positions are not bounded here: odometry drifts without limit,
and a goal off the map is a request that cannot be met (planning says it is unreachable), not a
malformed message.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from domain.model import ModelParams
from lcmtypes.gimbal_command_lcmt import gimbal_command_lcmt
from lcmtypes.gimbal_state_lcmt import gimbal_state_lcmt
from lcmtypes.guide_goal_lcmt import guide_goal_lcmt
from lcmtypes.hybrid_state_lcmt import hybrid_state_lcmt
from lcmtypes.leash_tension_lcmt import leash_tension_lcmt
from lcmtypes.occupancy_grid_lcmt import occupancy_grid_lcmt
from lcmtypes.process_status_lcmt import process_status_lcmt
from lcmtypes.state_estimator_lcmt import state_estimator_lcmt

#: The leash load cell's full scale: what a saturated cell reads, and the most any reading or
#: filtered tension can be, in either direction [N].
LOAD_CELL_FULL_SCALE_N = 500.0
#: The largest goal tolerance accepted: a destination is a place, and a tolerance wider than a
#: room makes every position "arrived" [m].
MAX_GOAL_TOLERANCE_M = 5.0
#: float32 fields carry about 7 significant digits: a bound is met within this relative slack.
_FLOAT32_SLACK = 1e-6

Check = Callable[[Any], str | None]


def _within(value: float, low: float, high: float) -> bool:
    slack = _FLOAT32_SLACK * max(abs(low), abs(high), 1.0)
    return low - slack <= value <= high + slack


def hybrid_state_check(params: ModelParams) -> Check:
    """The hybrid state as perception builds it: a wrapped bearing, a distance no longer than
    the leash and its stretch (l0 + max_stretch), slack or taut, a tension the cell can read,
    ages."""
    longest = params.leash_length + params.max_stretch

    def problem(msg: hybrid_state_lcmt) -> str | None:
        if msg.mode not in (0, 1):
            return f"mode {msg.mode} is neither 0 (slack) nor 1 (taut)"
        if not _within(msg.l, 0.0, longest):
            return f"l {msg.l:.3g} m outside [0, {longest:.3g}] (the leash and its stretch)"
        if not _within(msg.phi, -math.pi, math.pi):
            return f"phi {msg.phi:.3g} rad outside [-pi, pi]"
        return _tension_problem(msg.tension) or _age_problem(
            msg.tension_age, msg.pose_age, msg.person_age
        )

    return problem


def guide_goal_check(msg: guide_goal_lcmt) -> str | None:
    """A goal is a place the person can be said to have reached: a tolerance in
    (0, MAX_GOAL_TOLERANCE_M]; a heading, if asked for, within one turn either way."""
    if not 0.0 < msg.tolerance <= MAX_GOAL_TOLERANCE_M:
        return f"tolerance {msg.tolerance:.3g} m outside (0, {MAX_GOAL_TOLERANCE_M}]"
    if msg.has_theta and not _within(msg.theta, -2 * math.pi, 2 * math.pi):
        return f"theta {msg.theta:.3g} rad outside [-2 pi, 2 pi]"
    return None


def map_check(params: ModelParams) -> Check:
    """A map the guide can use: cells no coarser than the robot's radius (a coarser grid cannot
    say where the robot fits) and as many cells as width x height say."""

    def problem(msg: occupancy_grid_lcmt) -> str | None:
        if not 0.0 < msg.resolution <= params.robot_radius:
            return f"resolution {msg.resolution:.3g} m outside (0, {params.robot_radius}]"
        if msg.width <= 0 or msg.height <= 0 or msg.num_cells != msg.width * msg.height:
            return f"{msg.num_cells} cells for {msg.width} x {msg.height}"
        return None

    return problem


def leash_tension_check(msg: leash_tension_lcmt) -> str | None:
    return _tension_problem(msg.tension)


def state_estimator_check(msg: state_estimator_lcmt) -> str | None:
    """The robot's attitude as the stack reads it (rpy; yaw is perception's odometry heading):
    roll and yaw wrapped, pitch within +-pi/2."""
    roll, pitch, yaw = msg.rpy
    if not (_within(roll, -math.pi, math.pi) and _within(yaw, -math.pi, math.pi)):
        return f"rpy {roll:.3g}, {yaw:.3g} rad outside [-pi, pi]"
    if not _within(pitch, -math.pi / 2, math.pi / 2):
        return f"pitch {pitch:.3g} rad outside [-pi/2, pi/2]"
    return None


def gimbal_angles_check(msg: gimbal_state_lcmt | gimbal_command_lcmt) -> str | None:
    """A camera gimbal's angles, measured or commanded: pan within one turn either way, tilt
    within +-pi/2. Perception places every detection through the measured pan, so a garbage
    reading would put the person anywhere; the gimbal clamps a set-point to its travel, so a
    garbage one (pan 1e6) would turn the camera to its stop, away from the person, for as long
    as the garbage lasts (measured, `bench.faults` garbage_out_of_range)."""
    if not _within(msg.pan, -2 * math.pi, 2 * math.pi):
        return f"pan {msg.pan:.3g} rad outside [-2 pi, 2 pi]"
    if not _within(msg.tilt, -math.pi / 2, math.pi / 2):
        return f"tilt {msg.tilt:.3g} rad outside [-pi/2, pi/2]"
    return None


_PROCESS_STATES = (
    process_status_lcmt.STARTING,
    process_status_lcmt.RUNNING,
    process_status_lcmt.DEGRADED,
    process_status_lcmt.ERROR,
    process_status_lcmt.STOPPING,
)


def process_status_check(name: str) -> Check:
    """The heartbeat on `status_<name>`: it names that process, its state is one of the
    constants, its rate and counts are not negative. Supervision reads a heartbeat as the
    process alive in that state, so one that names another process or an unknown state must
    not count as anyone's."""

    def problem(msg: process_status_lcmt) -> str | None:
        if msg.name != name:
            return f"heartbeat of {msg.name!r} on {name!r}'s channel"
        if msg.state not in _PROCESS_STATES:
            return f"state {msg.state} is none of the process states"
        counts = (msg.decode_errors, msg.nonfinite_drops, msg.out_of_range_drops)
        if msg.loop_rate < 0.0 or min(counts) < 0 or msg.handler_errors < 0:
            return "negative loop rate or count"
        return None

    return problem


def _tension_problem(tension: float) -> str | None:
    if not _within(tension, -LOAD_CELL_FULL_SCALE_N, LOAD_CELL_FULL_SCALE_N):
        return f"tension {tension:.3g} N beyond the load cell's {LOAD_CELL_FULL_SCALE_N:.0f} N"
    return None


def _age_problem(*ages: float) -> str | None:
    if any(a < 0.0 for a in ages):
        return f"negative age in {', '.join(f'{a:.3g}' for a in ages)} s"
    return None

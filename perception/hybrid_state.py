"""The hybrid state estimate for planning and control (architecture §3; issue 4).

q = (x, y, theta, phi, l) from the localized robot pose and the tracked person: the leash unit
vector e_l = (cos(theta - phi), sin(theta - phi)) points from the person to the robot, so
psi = atan2(y - y_h, x - x_h), phi = theta - psi (0 = straight behind) and l = |x - x_h|:
at most l0 when slack; when taut at least l0 (the model's taut mode has l = l0, a shorter
measurement is noise) and at most l0 + max_stretch, the person trailing where leash and arm
give under the pull. This inverts `domain.model.person_position`, so the person is where it
was measured: clipped to l0, a person trailing 0.15 m was reported 0.15 m nearer the robot.

The mode comes from the load cell, low-pass filtered, against F_bar with a hysteresis band
(taut above F_bar + h, slack below F_bar - h), and from the geometry: taut also needs the person
to be about a leash length away. The estimate is valid only when the pose is OK and fresh, the
person track is confirmed and not lost, and the tension is fresh.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from domain.model import SLACK, TAUT, ModelParams
from domain.se2 import wrap_angle
from perception.config import HybridConfig


@dataclass(frozen=True)
class HybridEstimate:
    utime: int
    x: float
    y: float
    theta: float
    phi: float
    l: float
    mode: int  # domain.model.SLACK / TAUT
    tension: float  # filtered [N]
    tension_age: float  # [s]
    pose_age: float  # [s]
    person_age: float  # [s]
    valid: bool
    reason: str  # why not valid ("" when valid)


def leash_coordinates(
    robot: tuple[float, float, float], person_xy: tuple[float, float]
) -> tuple[float, float]:
    """(phi, l) of a person at `person_xy` seen from the robot pose (x, y, theta), unclipped."""
    dx, dy = robot[0] - person_xy[0], robot[1] - person_xy[1]  # person -> robot = l e_l
    psi = math.atan2(dy, dx)
    return float(wrap_angle(robot[2] - psi)), math.hypot(dx, dy)


class TensionFilter:
    """First-order low-pass of the load cell, with the time of the newest sample."""

    def __init__(self, time_constant: float) -> None:
        self.time_constant = time_constant
        self.value: float | None = None
        self.utime: int | None = None

    def add(self, utime: int, tension: float) -> None:
        if not math.isfinite(tension):
            return
        if self.value is None or self.utime is None:
            self.value, self.utime = tension, utime
            return
        dt = max(0.0, (utime - self.utime) * 1e-6)
        a = 1.0 - math.exp(-dt / self.time_constant) if self.time_constant > 0 else 1.0
        self.value += a * (tension - self.value)
        self.utime = max(self.utime, utime)

    def age(self, utime: int) -> float:
        return math.inf if self.utime is None else (utime - self.utime) * 1e-6


class ModeEstimator:
    """Taut/slack from the filtered tension with hysteresis, and the geometry."""

    def __init__(self, model: ModelParams, config: HybridConfig) -> None:
        self.model = model
        self.config = config
        self.mode = SLACK

    def update(self, tension: float | None, l: float | None) -> int:
        f_bar, h = self.model.f_bar, self.config.hysteresis
        near_full = l is None or l >= self.model.leash_length - self.config.taut_distance_tolerance
        if tension is None:
            self.mode = SLACK  # no load cell: never claim a taut leash
        elif self.mode == SLACK and tension >= f_bar + h and near_full:
            self.mode = TAUT
        elif self.mode == TAUT and (tension < f_bar - h or not near_full):
            self.mode = SLACK
        return self.mode


def hybrid_estimate(
    utime: int,
    robot: tuple[float, float, float] | None,
    pose_ok: bool,
    pose_fix_utime: int | None,
    person_xy: tuple[float, float] | None,
    person_ok: bool,
    person_age: float,
    tension: TensionFilter,
    mode: ModeEstimator,
    model: ModelParams,
    config: HybridConfig,
) -> HybridEstimate:
    """Combine the pieces at `utime`; every missing piece makes the estimate invalid, never
    silently old."""
    phi = l = math.nan
    if robot is not None and person_xy is not None and all(map(math.isfinite, person_xy)):
        phi, l = leash_coordinates(robot, person_xy)
    t_age = tension.age(utime)
    fresh_tension = t_age <= config.tension_max_age
    m = mode.update(tension.value if fresh_tension else None, l if math.isfinite(l) else None)
    if math.isfinite(l):
        l0 = model.leash_length
        l = min(max(l, l0), l0 + model.max_stretch) if m == TAUT else min(l, l0)
    pose_age = math.inf if pose_fix_utime is None else (utime - pose_fix_utime) * 1e-6
    reasons = []
    if robot is None or not pose_ok:
        reasons.append("pose not ok")
    elif pose_age > config.pose_max_age:
        reasons.append("pose stale")
    if not person_ok or not math.isfinite(l):
        reasons.append("person not tracked")
    elif person_age > config.person_max_age:
        reasons.append("person stale")
    if not fresh_tension:
        reasons.append("tension stale")
    x, y, theta = robot if robot is not None else (math.nan, math.nan, math.nan)
    return HybridEstimate(
        utime,
        x,
        y,
        theta,
        phi,
        l,
        m,
        tension.value if tension.value is not None else math.nan,
        t_age,
        pose_age,
        person_age,
        not reasons,
        ", ".join(reasons),
    )

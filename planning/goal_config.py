"""Goal semantics (architecture §4, issue 10): the goal is the person's destination; the final
configuration of the pair is the planner's to choose.

- No heading given: the person ends at the goal (or, if it is not clear there, at the nearest
  clear place within the tolerance) with the pair taut at whatever heading the route arrives.
- A heading given: the pair ends taut, the robot l0 ahead of the person along it, when that
  is clear; otherwise at the nearest feasible configuration with the person inside the
  tolerance, another heading or a slack leash, nearest meaning the least displacement of the
  robot from where the requested configuration puts it plus that of the person. The relaxation
  is said in `FinalConfig.note`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from domain.model import ModelParams
from domain.se2 import wrap_angle
from planning.footprint import Footprint

HEADINGS = 48  # candidate final headings [-] (7.5 deg apart)
RINGS = (0.25, 0.5)  # person positions tried, as shares of the tolerance [-]
RING_POINTS = 16  # per ring [-]
LEASH_STEP = 0.1  # slack final leash lengths tried, this far apart [m]
SLACK_WEIGHT = 1.0  # a slack final leash counts its shortening this much beyond the robot's
#                     displacement, so that another taut heading is preferred to a slack
#                     leash the robot would reach about as near [-]


@dataclass(frozen=True)
class FinalConfig:
    """Where the pair ends: the person at `person`, the leash direction `psi` (None: any,
    taut, one of `headings`) and robot-person distance `leash` (l0: taut)."""

    person: tuple[float, float]
    psi: float | None
    leash: float
    note: str
    headings: tuple[float, ...] = ()  # psi None: the clear taut leash directions there [rad]

    def nearest_heading(self, psi: float) -> float:
        """The clear taut heading at the goal nearest psi (psi None only)."""
        return min(self.headings, key=lambda h: abs(wrap_angle(h - psi)))

    def robot(self) -> tuple[float, float] | None:
        if self.psi is None:
            return None
        px, py = self.person
        return px + self.leash * math.cos(self.psi), py + self.leash * math.sin(self.psi)


def person_candidates(x: float, y: float, tolerance: float) -> list[tuple[float, float]]:
    """The goal, then rings inside the tolerance, nearest first (a fixed order)."""
    out = [(x, y)]
    for share in RINGS:
        r = share * tolerance
        out += [
            (x + r * math.cos(a), y + r * math.sin(a))
            for a in (2.0 * math.pi * i / RING_POINTS for i in range(RING_POINTS))
        ]
    return out


def pose_clear(fp: Footprint, px: float, py: float, psi: float, leash: float) -> bool:
    return fp.pair_slack(px, py, px + leash * math.cos(psi), py + leash * math.sin(psi)) >= 0.0


def leash_lengths(params: ModelParams) -> list[float]:
    """l0, then slack lengths down to one step above min_leash (a slack robot keeps beyond
    min_leash on its way there)."""
    n = math.floor((params.leash_length - params.min_leash) / LEASH_STEP - 1e-9)
    return [params.leash_length - i * LEASH_STEP for i in range(n + 1)]


def resolve_goal(
    fp: Footprint,
    params: ModelParams,
    x: float,
    y: float,
    tolerance: float,
    theta: float | None,
    arrival: float,
) -> FinalConfig | str:
    """The final configuration for a person goal, or why there is none (goal in collision).
    `arrival` (the bearing from the start to the goal [rad]) breaks ties between headings
    equally near: the one the pair turns least to reach."""
    places = [p for p in person_candidates(x, y, tolerance) if fp.person_slack(*p) >= 0.0]
    if not places:
        clearance = fp.person_distance(x, y)
        return (
            f"goal ({x:.2f}, {y:.2f}) in collision: no place for the person within "
            f"{RINGS[-1] * tolerance:.2f} m of it (person clearance {clearance:.2f} m at the "
            f"goal, needs {fp.person_threshold:.2f} m)"
        )
    l0 = params.leash_length
    headings = [2.0 * math.pi * i / HEADINGS for i in range(HEADINGS)]
    requested = theta
    if theta is None:
        for px, py in places:
            clear = tuple(psi for psi in headings if pose_clear(fp, px, py, psi, l0))
            if clear:
                return FinalConfig((px, py), None, l0, moved_note(x, y, px, py), clear)
        theta = 0.0  # no taut heading anywhere: the nearest slack one to an arbitrary heading
    elif places[0] == (x, y) and pose_clear(fp, x, y, theta, l0):
        return FinalConfig((x, y), theta, l0, "")
    wanted = (x + l0 * math.cos(theta), y + l0 * math.sin(theta))
    best: tuple[float, float, float, float] | None = None
    best_cost = math.inf
    for px, py in places:
        for leash in leash_lengths(params):
            for psi in [theta, *(theta + h for h in headings[1:])]:
                if not pose_clear(fp, px, py, psi, leash):
                    continue
                rx, ry = px + leash * math.cos(psi), py + leash * math.sin(psi)
                cost = (
                    math.hypot(rx - wanted[0], ry - wanted[1])
                    + math.hypot(px - x, py - y)
                    + SLACK_WEIGHT * (l0 - leash)
                    + 1e-3 * abs(wrap_angle(psi - arrival))
                )
                if cost < best_cost - 1e-9:
                    best, best_cost = (px, py, wrap_angle(psi), leash), cost
    if best is None:
        return (
            f"goal ({x:.2f}, {y:.2f}) in collision: the person fits there but the pair does "
            "not, at any heading or leash length"
        )
    px, py, psi, leash = best
    if requested is None:
        parts = [f"no taut final configuration: planned to heading {psi:.2f}"]
    else:
        parts = [f"heading {requested:.2f} infeasible: planned to heading {psi:.2f}"]
    if leash < l0 - 1e-9:
        parts.append(f"with a slack leash l = {leash:.2f} m")
    if moved := moved_note(x, y, px, py):
        parts.append(moved)
    return FinalConfig((px, py), psi, leash, ", ".join(parts))


def moved_note(x: float, y: float, px: float, py: float) -> str:
    d = math.hypot(px - x, py - y)
    return "" if d < 1e-9 else f"person goal moved {d:.2f} m to ({px:.2f}, {py:.2f})"

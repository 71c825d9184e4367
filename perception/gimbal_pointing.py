"""Pan/tilt set-point that keeps the guided person centred in the depth camera (issue 4).

The target is the track's prediction a little ahead (the gimbal slews at a limited rate), at
torso height, seen from the optical centre (`depth_image_lcmt` convention: pan about body z
from body x, tilt positive down). Before the first track the camera looks straight behind the
robot, where the leash holds the person; once the track is lost it sweeps slowly around the
direction the person was last seen in (they are still on the leash, and near there). Pan is
chosen among its 2 pi equivalents as the one nearest to the gimbal's measured pan, clamped to
the gimbal's travel, so it does not unwind through the front while the target is still in view
from the travel's end; past that it unwinds to the equivalent within the travel (the travel,
7.2 rad, holds one for every direction).
"""

from __future__ import annotations

import math

from domain.se2 import wrap_angle
from perception.config import GimbalPointingConfig


def nearest_pan(
    pan: float, current: float | None, limits: tuple[float, float], hold: float
) -> float:
    """The 2 pi equivalent of `pan` closest to the `current` pan, clamped to `limits` when it
    lies at most `hold` past one (the target still in view from there: no unwinding the other
    way round); farther past, the equivalent closest to `current` within the limits."""
    base = float(wrap_angle(pan))
    ref = 0.0 if current is None else current
    candidates = [base + k * 2 * math.pi for k in (-1, 0, 1)]
    best = min(candidates, key=lambda p: abs(p - ref))
    inside = [p for p in candidates if limits[0] <= p <= limits[1]]  # none: a travel < a turn
    if inside and not limits[0] - hold <= best <= limits[1] + hold:
        return min(inside, key=lambda p: abs(p - ref))
    return min(max(best, limits[0]), limits[1])


def aim_at(
    robot: tuple[float, float, float],
    target_xy: tuple[float, float],
    mount: tuple[float, float, float],
    config: GimbalPointingConfig,
    current_pan: float | None,
) -> tuple[float, float]:
    """(pan, tilt) that points the optical axis at the target's torso."""
    c, s = math.cos(robot[2]), math.sin(robot[2])
    dx, dy = target_xy[0] - robot[0], target_xy[1] - robot[1]
    bx, by = c * dx + s * dy - mount[0], -s * dx + c * dy - mount[1]
    horizontal = math.hypot(bx, by)
    limits = (config.pan_min, config.pan_max)
    pan = nearest_pan(math.atan2(by, bx), current_pan, limits, config.hold_past_limit)
    tilt = math.atan2(mount[2] - config.aim_height, max(horizontal, 1e-3))
    return pan, min(max(tilt, config.tilt_min), config.tilt_max)


def search_pattern(
    t: float,
    config: GimbalPointingConfig,
    current_pan: float | None,
    sweep: bool,
    centre: tuple[float, float] | None = None,
) -> tuple[float, float]:
    """(pan, tilt) with no track: about `centre` (pan, tilt; default behind the robot),
    sweeping when `sweep`."""
    offset = 0.0
    if sweep and config.sweep_period > 0:
        offset = config.sweep_amplitude * math.sin(2 * math.pi * t / config.sweep_period)
    pan, tilt = centre if centre is not None else (config.home_pan, config.home_tilt)
    limits = (config.pan_min, config.pan_max)
    return nearest_pan(pan + offset, current_pan, limits, config.hold_past_limit), tilt

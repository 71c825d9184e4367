"""What a view of a run draws, computed once from the stack's LCM messages and shared by the
live browser view and the MCAP export, so both show the same geometry in the same colours:
the robot-person pair (footprints, leash coloured by mode), scan points in the map frame,
planned tracks of robot and person, the tracked person's covariance ellipse, the depth frame
and the map as an image. No viewer SDK here."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from domain.model import TAUT, Q, person_position
from domain.occupancy_map import OccupancyGrid
from domain.se2 import transform_points
from perception.person_detection import decode_depth_png
from perception.scan_matching import scan_to_points

RGB = tuple[int, int, int]

#: Every channel a view of the run draws (what a live view subscribes to).
DRAWN_CHANNELS = (
    "map", "hybrid_state", "human_state", "lidar_scan", "depth_image", "global_path",
    "local_plan", "leash_tension", "sim_ground_truth", "guide_goal",
)  # fmt: skip

#: A channel's messages closer than this to the last one drawn are skipped [s, message time]:
#: the view draws no faster, and a lockstep run forwards no faster to a live view.
MIN_INTERVAL_S = {
    "depth_image": 0.5, "hybrid_state": 0.05, "leash_tension": 0.02, "sim_ground_truth": 0.1,
}  # fmt: skip


class Thinning:
    """Which messages of the busiest channels to draw, on the messages' own clock, so that a
    replay and a live run draw the same frames."""

    def __init__(self) -> None:
        self._last: dict[str, int] = {}

    def due(self, channel: str, utime: int) -> bool:
        interval = MIN_INTERVAL_S.get(channel)
        last = self._last.get(channel)
        if interval is not None and last is not None and 0 <= utime - last < interval * 1e6:
            return False
        self._last[channel] = utime
        return True


#: Colours (sRGB, 0-255) shared by every view of a run.
ROBOT: RGB = (30, 110, 255)
PERSON: RGB = (255, 150, 20)
LEASH_TAUT: RGB = (225, 30, 45)
LEASH_SLACK: RGB = (40, 200, 90)
GLOBAL_PATH: RGB = (170, 90, 230)
LOCAL_PLAN: RGB = (0, 200, 220)
SCAN: RGB = (255, 60, 200)
TRACK: RGB = (250, 220, 0)
GOAL: RGB = (20, 170, 60)
TRUTH: RGB = (255, 255, 255)
MAP_FREE: RGB = (236, 236, 228)
MAP_OCCUPIED: RGB = (95, 60, 35)
MAP_UNKNOWN: RGB = (150, 150, 150)

#: The covariance ellipse drawn around the tracked person spans this many standard deviations.
COVARIANCE_SIGMAS = 2.0


def leash_colour(mode: int) -> RGB:
    return LEASH_TAUT if mode == TAUT else LEASH_SLACK


@dataclass(frozen=True)
class Pair:
    """The robot-leash-person system as the stack believes it is (from `hybrid_state`)."""

    robot: tuple[float, float, float]  # x, y, theta [m, m, rad]
    person: tuple[float, float]  # [m]
    mode: int  # 0 slack, 1 taut
    tension: float  # [N]


def pair_from_hybrid(msg) -> Pair:
    """`hybrid_state_lcmt` -> the pair; the person is at x - l e_l (domain.model)."""
    px, py = person_position(Q(msg.x, msg.y, msg.theta, msg.phi, msg.l))
    return Pair((msg.x, msg.y, msg.theta), (float(px), float(py)), int(msg.mode), msg.tension)


def heading_tip(pose: tuple[float, float, float], length: float) -> tuple[float, float]:
    """The point `length` ahead of a pose (to show which way the robot faces)."""
    return pose[0] + length * math.cos(pose[2]), pose[1] + length * math.sin(pose[2])


def scan_in_map(scan, pose: tuple[float, float, float]) -> np.ndarray:
    """(N, 2) map-frame points of a `lidar_scan_lcmt`'s valid returns seen from `pose`."""
    body = scan_to_points(
        np.asarray(scan.ranges), scan.angle_min, scan.angle_increment,
        max(scan.range_min, 1e-6), scan.range_max,
    )  # fmt: skip
    return transform_points(pose, body)


def plan_tracks(msg) -> tuple[np.ndarray, np.ndarray]:
    """(N, 2) robot and (N, 2) person positions along a `global_path_lcmt`/`local_plan_lcmt`."""
    q = Q(*(np.asarray(getattr(msg, f), dtype=float) for f in ("x", "y", "theta", "phi", "l")))
    px, py = person_position(q)
    return np.column_stack((q.x, q.y)), np.column_stack((px, py))


def covariance_ellipse(cov: np.ndarray) -> tuple[float, float, float]:
    """Half-axes (a >= b) [m] and orientation [rad] of the COVARIANCE_SIGMAS ellipse of a 2x2
    position covariance."""
    cov = 0.5 * (np.asarray(cov, dtype=float) + np.asarray(cov, dtype=float).T)
    values, vectors = np.linalg.eigh(cov)
    values = np.clip(values, 0.0, None)
    a, b = COVARIANCE_SIGMAS * np.sqrt(values[::-1])
    return float(a), float(b), float(math.atan2(vectors[1, 1], vectors[0, 1]))


def ellipse_outline(
    centre: tuple[float, float], a: float, b: float, angle: float, n: int = 48
) -> np.ndarray:
    """(n + 1, 2) closed outline of an ellipse."""
    t = np.linspace(0.0, 2.0 * math.pi, n + 1)
    pts = np.column_stack((a * np.cos(t), b * np.sin(t)))
    return transform_points((centre[0], centre[1], angle), pts)


def track_position_cov(msg) -> np.ndarray:
    """The 2x2 position block of a `human_state_lcmt`'s (x, y, vx, vy) covariance."""
    return np.asarray(msg.cov, dtype=float).reshape(4, 4)[:2, :2]


def depth_frame(msg) -> np.ndarray | None:
    """A `depth_image_lcmt`'s 16-bit depth as (H, W) uint16 raw units; None if undecodable."""
    img = decode_depth_png(msg.png)
    if img is None or img.shape != (msg.height, msg.width):
        return None
    return img.astype(np.uint16, copy=False)


def map_rgb(grid: OccupancyGrid) -> np.ndarray:
    """(H, W, 3) uint8 picture of the map, row 0 at y = origin_y (the grid's own order)."""
    img = np.empty((*grid.occupied.shape, 3), dtype=np.uint8)
    img[:] = MAP_FREE
    img[grid.unknown] = MAP_UNKNOWN
    img[grid.occupied] = MAP_OCCUPIED
    return img


def yaw_quaternion(theta: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation by `theta` about z."""
    return 0.0, 0.0, math.sin(0.5 * theta), math.cos(0.5 * theta)

"""Configuration of the perception process (frozen dataclasses, units in comments), read from a
scenario with `scenario.section("perception", PerceptionConfig)`.

Sections: `localization` (the lidar localizer, perception.localization), `detection` (depth
person detector), `tracking` (person Kalman filter), `gimbal` (camera pointing), `hybrid`
(tension filter and mode estimate of architecture §3) and `rates` (publication rates).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from perception.localization import LocalizationConfig


@dataclass(frozen=True)
class DetectionConfig:
    """Floor-plane clustering of a depth frame into people (perception.person_detection)."""

    max_columns: int = 160  # frames are subsampled to at most this many columns [px]
    min_range: float = 0.2  # nearer returns are the robot or noise [m]
    max_range: float = 8.0  # farther returns are too sparse to classify [m]
    floor_margin: float = 0.12  # points lower than this above the floor are floor [m]
    ceiling_height: float = 2.5  # points higher than this are ceiling/structure [m]
    cell_size: float = 0.05  # floor-plane grid cell [m]
    min_cell_area: float = 0.002  # visible surface in a cell for it to count as occupied [m^2]
    smoothing: float = 0.075  # std of the Gaussian that smooths the surface map [m]
    peak_separation: float = 0.25  # surface peaks closer than this are one (torso depth) [m]
    valley_ratio: float = 0.75  # peaks with no dip below this fraction between them: one object
    min_area: float = 0.25  # visible surface of a person, ~1/3 of a 0.45 x 1.7 m back [m^2]
    min_top: float = 1.0  # lowest person top (unless cut by the image's top edge) [m]
    min_cut_top: float = 0.5  # lowest visible top of a person cut by the image's top edge [m]
    min_cut_width: float = 0.1  # a cut person shows at least this width per height (a leg) [m]
    min_cut_area: float = 0.04  # ... and at least this visible surface [m^2]
    min_cut_columns: int = 4  # ... over at least this many (subsampled) image columns [-]
    occluder_margin: float = 0.2  # a surface this much nearer beside a body hides part of it [m]
    max_top: float = 2.3  # tallest person [m]
    max_bottom: float = 0.5  # a person stands on the floor: lowest point below this [m]
    max_width: float = 1.0  # widest footprint of one person (arms out) [m]
    max_group_extent: float = 3.0  # a connected footprint longer than this is a wall [m]
    # Flat vertical surfaces are not people: a plane (or two at a corner) at least this wide,
    # within this tolerance of the surface averaged in cells of plane_cell, is rejected.
    min_plane_width: float = 0.12  # [m]; narrower pieces hold too few cells to judge
    min_corner_face: float = 0.3  # [m]; half a body's visible arc is <= 0.25 m and near flat
    min_corner_angle: float = 1.2  # two faces meet at a corner this sharp, 70 deg (box: 90) [rad]
    plane_tolerance: float = 0.01  # at most [m]; a whole leg's arc leaves 0.22 r, 1.5 cm
    body_radius: float = 0.3  # the flattest part of a body (the back) curves at least this [m]
    plane_cell: float = 0.05  # [m]
    max_plane_tilt: float = 0.26  # a plane whose normal is within this of horizontal [rad]
    depth_noise: float = 0.002  # sensor depth noise std / z^2 (D435, Kinect ~0.0015) [1/m]
    depth_bias: float = 0.177  # axis behind the visible centroid: pi/4 r, cylinder r 0.225 [m]
    body_half_width: float = 0.225  # the axis lies this far inside a silhouette edge [m]
    # Points this close to mapped walls do not find people (remnants of walls seen with the
    # localization's error would); those farther than `wall_surface` (a cell's half diagonal
    # and 2.5 cm of pose and depth error) still count in the position of a person beside them,
    # within `beside_reach` of the rest of the body (a body's width less a leg's).
    map_clearance: float = 0.15  # [m]
    wall_surface: float = 0.06  # [m]
    beside_reach: float = 0.35  # [m]

    def __post_init__(self) -> None:
        if self.max_columns < 16:
            raise ValueError("max_columns must be at least 16")
        if not 0 < self.min_range < self.max_range:
            raise ValueError("need 0 < min_range < max_range")
        if not 0 <= self.floor_margin < self.min_cut_top <= self.min_top <= self.max_top:
            raise ValueError("need floor_margin < min_cut_top <= min_top <= max_top")
        if self.cell_size <= 0 or self.peak_separation <= self.cell_size:
            raise ValueError("need 0 < cell_size < peak_separation")


@dataclass(frozen=True)
class TrackingConfig:
    """Constant-velocity Kalman filter of the guided person (perception.person_tracking)."""

    accel_std: float = 1.0  # white-acceleration process noise [m/s^2]
    measurement_std: float = 0.08  # detection position noise [m]
    gate_chi2: float = 9.21  # Mahalanobis gate, chi2(2 dof) at 99 % [-]
    leash_margin: float = 0.5  # a detection farther than l0 + this from the robot is not ours [m]
    taut_gate: float = 0.4  # taut: a detection farther than this from l0 + F / k is not ours [m]
    init_max_distance: float = 0.8  # a first fix must lie this close to the expected person [m]
    reacquire_speed: float = 1.0  # ... plus this x the time since a lost track's last fix [m/s]
    # False detections seen beside the confirmed person, remembered in the map frame so that
    # none can restart a lost track: this long [s], this many points, within this radius [m].
    clutter_memory: float = 30.0
    clutter_points: int = 200
    clutter_radius: float = 0.3
    confirm_hits: int = 3  # associated detections before a tentative track is confirmed [-]
    coast_after: float = 0.2  # without a detection this long the track is coasting [s]
    # ... and this long it is lost [s]: 7 camera frames, where normal guiding misses none (the
    # planner safe-stops on a lost track, and a re-acquired one resumes the mission)
    lost_after: float = 0.5
    lost_position_std: float = 0.6  # ... or when the position std grows beyond this [m]
    taut_measurement: bool = True  # use l = l0 when taut (beyond the paper; off = paper's way)
    taut_std: float = 0.03  # std of the taut-leash pseudo-measurement [m]
    # Taut leash + the person's arm, l = l0 + F / k (0: inextensible) [N/m]. `apps.identify`
    # fits it from a taut log; 437-461 N/m on paper_doorway seeds 1-2 of the default sim person
    # (arm 450 N/m in series with the 2000 N/m leash). A real robot must identify its own.
    leash_stiffness: float = 450.0
    initial_position_std: float = 0.3  # [m]
    initial_velocity_std: float = 0.5  # [m/s]
    max_speed: float = 2.0  # velocity clamp of the estimate (people walk slower) [m/s]

    def __post_init__(self) -> None:
        if self.coast_after >= self.lost_after:
            raise ValueError("coast_after must be shorter than lost_after")
        if min(self.accel_std, self.measurement_std, self.taut_std, self.gate_chi2) <= 0:
            raise ValueError("noise figures and the gate must be positive")


@dataclass(frozen=True)
class GimbalPointingConfig:
    """Camera pointing at the tracked person (perception.gimbal_pointing)."""

    aim_height: float = 0.9  # aim at the person's torso, this high above the floor [m]
    lookahead: float = 0.1  # aim at the track's prediction this far ahead [s]
    home_pan: float = math.pi  # with no track: look straight behind the robot [rad]
    home_tilt: float = 0.0  # [rad], positive looks down
    sweep_amplitude: float = 0.6  # lost: sweep +- this about home [rad]
    sweep_period: float = 4.0  # [s]
    pan_min: float = -3.6  # the gimbal's travel [rad]
    pan_max: float = 3.6  # [rad]
    # A target this far past the travel's end is still in view from it (half of the camera's
    # 79.5 degree field is 0.69 rad): the pan holds at the end. Farther, it unwinds through
    # the front to the target's equivalent within the travel: held at the end, a robot that
    # circled its standing person lost them for good (long_corridor, 120 s) [rad]
    hold_past_limit: float = 0.4
    tilt_min: float = -0.5  # [rad]
    tilt_max: float = 0.8  # [rad]


@dataclass(frozen=True)
class HybridConfig:
    """Hybrid state estimate q, mode and filtered tension (perception.hybrid_state)."""

    tension_time_constant: float = 0.05  # first-order low-pass of the load cell [s]
    hysteresis: float = 2.0  # taut above F_bar + h, slack below F_bar - h [N]
    taut_distance_tolerance: float = 0.15  # taut also needs l >= l0 - this [m]
    tension_max_age: float = 0.1  # older tension: hybrid state invalid [s]
    pose_max_age: float = 0.5  # older localization fix: invalid [s]
    person_max_age: float = 1.5  # older person detection: invalid [s]


@dataclass(frozen=True)
class RatesConfig:
    """Publication rates; the service table's figures are the defaults [Hz]."""

    hybrid_state: float = 50.0
    robot_pose_odom: float = 100.0
    gimbal_command: float = 15.0
    map: float = 0.5


@dataclass(frozen=True)
class PerceptionConfig:
    localization: LocalizationConfig = field(default_factory=LocalizationConfig)
    detection: DetectionConfig = field(default_factory=DetectionConfig)
    tracking: TrackingConfig = field(default_factory=TrackingConfig)
    gimbal: GimbalPointingConfig = field(default_factory=GimbalPointingConfig)
    hybrid: HybridConfig = field(default_factory=HybridConfig)
    rates: RatesConfig = field(default_factory=RatesConfig)

"""Configuration of the simulated world (architecture §5), read from a scenario's `sim:` section
with `scenario.section("sim", SimConfig)`. Every figure has its unit; every default is chosen to
look like the paper's setup (Mini Cheetah, rplidar A1, RealSense D435 on a pan/tilt gimbal, a
guided person walking at about 0.7 m/s) and was tuned so that identifying the paper's model on a
sim log gives about the paper's numbers (alpha ~ [0.8, 0.8, 0.6, 0.8], F ~ 110 v + 16 N).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

from domain.config import from_dict, require_positive


@dataclass(frozen=True)
class RobotConfig:
    """The Mini Cheetah's velocity tracking (Cheetah-Software, architecture §2) and its body."""

    radius: float | None = None  # collision footprint [m]; None = the scenario model's
    body_height: float = 0.29  # trotting body height, reported in state_estimator.p[2] [m]
    control_dt: float = 0.002  # locomotion controller tick [s]
    deadband: float = 0.075  # stick deadband [m/s or rad/s]
    filter_coeff: float = 0.1  # low-pass coefficient per tick, applied twice in cascade [-]
    max_vx: float = 3.0  # controller clip |vx| [m/s]
    max_vy: float = 2.0  # |vy| [m/s]
    max_omega: float = 2.5  # |omega| [rad/s]
    command_timeout: float = 0.1  # no valid `interface` for this long -> command zero [s]
    # Leash drag: the taut leash pulls on the robot's back. The convex MPC rejects the force
    # only partly: the achieved velocity drops by F / drag_compliance along the leash, the
    # loaded legs slip (speed / (1 + F / slip_force) in every direction) and the yaw rate
    # drops to omega / (1 + F / yaw_force).
    drag_compliance: float = 3000.0  # [N*s/m]
    slip_force: float = 350.0  # [N]
    yaw_force: float = 70.0  # [N]
    # Trotting gait noise: a body sway at the gait frequency plus random velocity jitter.
    gait_frequency: float = 2.5  # trot frequency [Hz]
    gait_sway_speed: float = 0.03  # lateral sway velocity amplitude at full speed [m/s]
    gait_surge_speed: float = 0.02  # forward surge velocity amplitude at full speed [m/s]
    velocity_noise: float = 0.02  # std of random velocity jitter (OU, tau 0.1 s) [m/s]
    yaw_rate_noise: float = 0.03  # std of random yaw-rate jitter (OU) [rad/s]
    gait_roll: float = 0.02  # roll amplitude while trotting [rad]
    gait_pitch: float = 0.01  # pitch amplitude while trotting [rad]

    def __post_init__(self) -> None:
        require_positive(
            self,
            "control_dt",
            "max_vx",
            "max_vy",
            "max_omega",
            "command_timeout",
            "drag_compliance",
            "slip_force",
            "yaw_force",
        )
        if not 0 < self.filter_coeff <= 1:
            raise ValueError(f"filter_coeff must be in (0, 1], got {self.filter_coeff}")


@dataclass(frozen=True)
class LeashConfig:
    """A nearly inextensible leash with a load cell at the robot end."""

    length: float | None = None  # rest length l0, centre to centre [m]; None = model's
    stiffness: float = 2000.0  # spring constant of the leash itself beyond l0 [N/m]
    damping: float = 150.0  # damping beyond l0 [N*s/m]
    slack_tension: float = 3.0  # load-cell reading of the hanging leash when slack [N]
    cell_noise: float = 3.0  # load-cell noise std [N]
    cell_dropout: float = 0.0  # probability a reading is sent invalid [-]

    def __post_init__(self) -> None:
        require_positive(self, "stiffness")


@dataclass(frozen=True)
class PersonConfig:
    """The guided person: a mass pulled along the leash against a walking resistance
    F_resist = breakaway + resistance * v (+ overspeed_resistance above the comfortable speed),
    who turns toward the leash after a reaction delay, plus a preferred heading offset that
    wanders. The defaults are the `default` profile of PERSON_PROFILES: a person who does not
    follow the model exactly (its 1 s person prediction error is near the paper's 0.176 m)."""

    radius: float | None = None  # collision footprint [m]; None = the scenario model's
    mass: float = 70.0  # [kg]
    breakaway: float = 18.5  # pull needed to start/keep walking (Coulomb-like) [N]
    resistance: float = 90.0  # walking resistance per speed (the model's beta1) [N*s/m]
    lateral_resistance: float = 400.0  # resistance to side-stepping [N*s/m]
    arm_stiffness: float = 450.0  # the arm holding the leash gives this much, in series [N/m]
    max_speed: float = 0.8  # walking speed limit [m/s]
    comfortable_speed: float = 0.8  # above it the person resists more [m/s]
    overspeed_resistance: float = 150.0  # extra resistance per speed above it [N*s/m]
    reaction_delay: float = 0.3  # the person turns toward where the leash pulled this long ago [s]
    turn_time_constant: float = 0.3  # heading follows the delayed leash direction [s]
    step_frequency: float = 1.8  # [Hz] (two steps per stride)
    step_surge: float = 0.08  # resistance modulation by the steps, fraction of the total [-]
    sway_force: float = 15.0  # lateral sway force amplitude at the stride frequency [N]
    resistance_noise: float = 0.08  # random walking-effort variation (OU, tau 0.5 s), fraction [-]
    # Hesitations (a blindfolded walker's occasional short holding-back): Poisson events during
    # which the walking resistance rises; they give the tension residual its heavy tails.
    hesitation_rate: float = 0.2  # events per second of walking [1/s]
    hesitation_duration: float = 0.3  # [s]
    hesitation_strength: float = 1.2  # extra resistance during one, fraction [-]
    # Stops: Poisson events (per second of walking) in which the person stands and holds back
    # with up to `stop_hold_force` beyond the breakaway for a random 1-2 s.
    stop_rate: float = 0.0  # [1/s]
    stop_min_s: float = 1.0  # [s]
    stop_max_s: float = 2.0  # [s]
    stop_hold_force: float = 40.0  # [N]
    # Heading offset from the leash direction: a constant preference (walking beside the
    # robot's track, + = left) plus a slow random wander (OU, std and time constant).
    walk_offset: float = 0.0  # [rad]
    wander_angle: float = 0.1  # [rad]
    wander_time: float = 2.0  # [s]
    height: float = 1.7  # body height (rendered cylinder) [m]
    body_radius: float = 0.225  # rendered/occluding body radius (0.45 m wide) [m]

    def __post_init__(self) -> None:
        require_positive(
            self,
            "mass",
            "resistance",
            "lateral_resistance",
            "arm_stiffness",
            "max_speed",
            "comfortable_speed",
            "reaction_delay",
            "turn_time_constant",
            "wander_time",
            "height",
            "body_radius",
        )
        if not 0 < self.stop_min_s <= self.stop_max_s:
            raise ValueError("need 0 < stop_min_s <= stop_max_s")
        for name in ("stop_rate", "wander_angle", "overspeed_resistance", "stop_hold_force"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must not be negative, got {getattr(self, name)}")


# People who are not the model: overrides of PersonConfig's defaults (the `default` profile),
# chosen in a scenario's sim section (`sim: {profile: hesitant}`) or by the scenario suite.
PERSON_PROFILES: dict[str, dict] = {
    "default": {},
    # The person the sim had before the profiles: close to the model (1 s prediction error
    # ~0.04 m); identifying the model on it gives the paper's alpha, beta and sigma.
    "compliant": {"arm_stiffness": 1e9, "wander_angle": 0.0},
    "slow": {"comfortable_speed": 0.3, "max_speed": 0.5},
    "brisk": {"comfortable_speed": 0.8, "max_speed": 1.0, "resistance": 75.0},
    "slow_reaction": {"reaction_delay": 0.6, "turn_time_constant": 0.5},
    "quick_reaction": {"reaction_delay": 0.2, "turn_time_constant": 0.2},
    "swaying": {"sway_force": 45.0, "lateral_resistance": 250.0},
    "hesitant": {"stop_rate": 0.1},
    "resisting": {"resistance": 160.0, "breakaway": 25.0},
    "offset": {"walk_offset": 0.3},
}


@dataclass(frozen=True)
class LidarConfig:
    """rplidar-A1-like planar lidar (contract: 360 beams from -pi, ccw, 0 = no return)."""

    offset_x: float = 0.0  # mount in the body frame [m]
    offset_y: float = 0.0  # [m]
    num_beams: int = 360
    range_min: float = 0.15  # [m]
    range_max: float = 12.0  # [m]
    range_noise: float = 0.01  # std at 0 m [m]
    range_noise_per_m: float = 0.005  # extra std per metre of range [-]
    dropout: float = 0.02  # probability of a missing return per beam [-]

    def __post_init__(self) -> None:
        require_positive(self, "num_beams", "range_max")


@dataclass(frozen=True)
class CameraConfig:
    """RealSense-D435-like depth camera on the gimbal."""

    width: int = 320  # [px]
    height: int = 240  # [px]
    hfov_deg: float = 79.5  # horizontal field of view (D435 depth at 4:3) [deg]
    mount_x: float = -0.1  # optical centre in the body frame, with the gimbal [m]
    mount_y: float = 0.0  # [m]
    mount_z: float = 0.45  # above the floor [m]
    depth_min: float = 0.2  # [m]
    depth_max: float = 10.0  # [m]
    depth_noise: float = 0.002  # std = depth_noise * z^2 [1/m]
    invalid_fraction: float = 0.01  # pixels randomly without a return [-]
    wall_height: float = 2.0  # map cells are extruded to this height [m]
    azimuth_oversample: float = 2.0  # wall rays per image column [-]

    def __post_init__(self) -> None:
        require_positive(self, "width", "height", "hfov_deg", "depth_max", "azimuth_oversample")
        if self.hfov_deg >= 170:
            raise ValueError(
                f"hfov_deg must be below 170 for a pinhole camera, got {self.hfov_deg}"
            )

    @property
    def fx(self) -> float:
        return 0.5 * self.width / math.tan(math.radians(self.hfov_deg) / 2)


@dataclass(frozen=True)
class GimbalConfig:
    """Pan/tilt servo gimbal: rate-limited tracking of `gimbal_command`."""

    home_pan: float = math.pi  # looking back at the person [rad]
    home_tilt: float = 0.15  # [rad], positive looks down
    max_pan_rate: float = 4.0  # [rad/s]
    max_tilt_rate: float = 3.0  # [rad/s]
    pan_min: float = -3.6  # [rad]
    pan_max: float = 3.6  # [rad]
    tilt_min: float = -0.5  # [rad]
    tilt_max: float = 1.0  # [rad]


@dataclass(frozen=True)
class OdometryConfig:
    """Leg/IMU odometry errors (`state_estimator`): it drifts, lidar localization corrects it."""

    speed_scale_error: float = 0.02  # systematic scale of measured speed [-]
    yaw_rate_bias: float = 0.003  # gyro bias [rad/s]
    velocity_noise: float = 0.01  # measurement noise std [m/s]
    yaw_rate_noise: float = 0.01  # [rad/s]


@dataclass(frozen=True)
class RatesConfig:
    physics: float = 500.0  # physics and `state_estimator` [Hz]
    lidar: float = 10.0  # [Hz]
    camera: float = 15.0  # [Hz]
    tension: float = 100.0  # [Hz]
    gimbal_state: float = 50.0  # [Hz]
    ground_truth: float = 50.0  # [Hz]

    def __post_init__(self) -> None:
        require_positive(self, *(f.name for f in fields(self)))


@dataclass(frozen=True)
class SimConfig:
    robot: RobotConfig = field(default_factory=RobotConfig)
    leash: LeashConfig = field(default_factory=LeashConfig)
    person: PersonConfig = field(default_factory=PersonConfig)
    lidar: LidarConfig = field(default_factory=LidarConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    gimbal: GimbalConfig = field(default_factory=GimbalConfig)
    odometry: OdometryConfig = field(default_factory=OdometryConfig)
    rates: RatesConfig = field(default_factory=RatesConfig)
    profile: str = "default"  # the person: a key of PERSON_PROFILES, under `person:` overrides
    noise: bool = True  # false: every noise source off (for tests of the deterministic parts)
    seed_offset: int = 0  # added to the run's seed, to vary the sim alone [-]

    def __post_init__(self) -> None:
        if self.profile not in PERSON_PROFILES:
            raise ValueError(
                f"profile must be one of {', '.join(PERSON_PROFILES)}, got {self.profile!r}"
            )


def sim_config(section: dict, where: str) -> SimConfig:
    """A scenario's sim section as a SimConfig: the person is the section's profile (default
    `default`) with the section's own `person:` keys over it."""
    section = dict(section)
    name = section.get("profile", "default")
    overrides = PERSON_PROFILES.get(name, {}) if isinstance(name, str) else {}
    person = section.get("person", {})
    if isinstance(person, dict):
        section["person"] = {**overrides, **person}
    return from_dict(SimConfig, section, where)

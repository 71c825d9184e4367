"""The perception process (architecture §2): lidar localization, person detection and tracking,
gimbal pointing and the hybrid state, as one `runtime.node.Node`.

Inputs: `state_estimator` (drifting leg odometry), `lidar_scan`, `depth_image`, `leash_tension`,
`gimbal_state`. Outputs: `robot_pose` at scan rate (the localizer's fix), `robot_pose_odom` at
100 Hz (the fix carried forward by odometry), `human_state` and `gimbal_command` at camera rate,
`hybrid_state` at 50 Hz (the main task) and the scenario's `map` at 0.5 Hz.

Bad input never crashes and never yields a confident wrong output: undecodable or mis-sized
depth frames, NaN ranges and empty scans are counted in the status detail; a lost pose, a lost
person track or a stale tension make `hybrid_state.valid` false with the reason in the status.
"""

from __future__ import annotations

import math

import numpy as np

from domain.model import TAUT, ModelParams
from domain.occupancy_map import OccupancyGrid
from domain.scenario import Scenario
from domain.se2 import transform_points
from lcmtypes.depth_image_lcmt import depth_image_lcmt
from lcmtypes.gimbal_command_lcmt import gimbal_command_lcmt
from lcmtypes.gimbal_state_lcmt import gimbal_state_lcmt
from lcmtypes.human_state_lcmt import human_state_lcmt
from lcmtypes.hybrid_state_lcmt import hybrid_state_lcmt
from lcmtypes.leash_tension_lcmt import leash_tension_lcmt
from lcmtypes.lidar_scan_lcmt import lidar_scan_lcmt
from lcmtypes.robot_pose_lcmt import robot_pose_lcmt
from lcmtypes.state_estimator_lcmt import state_estimator_lcmt
from perception.config import PerceptionConfig
from perception.gimbal_pointing import aim_at, search_pattern
from perception.hybrid_state import (
    HybridEstimate,
    ModeEstimator,
    TensionFilter,
    hybrid_estimate,
)
from perception.localization import STATUS_LOST, STATUS_OK, LocalizationResult, Localizer
from perception.person_detection import (
    CameraIntrinsics,
    FloorFrame,
    PersonDetector,
    mapped_wall_distance,
)
from perception.person_tracking import (
    COASTING,
    LOST,
    NONE,
    TRACK_STATE_NAMES,
    TRACKING,
    PersonTracker,
)
from runtime.input_bounds import gimbal_angles_check, leash_tension_check, state_estimator_check
from runtime.node import Node, NodeState

MAX_AGE_S = 1e6  # ages are published finite (a NaN/inf field would be dropped by receivers)
#: A robot that moved this far (by odometry) between two scans sees a different scan: the beams
#: along its motion change by about as much, many times a lidar's range resolution [m, rad].
FROZEN_SCAN_MOTION = 0.01


def _finite(v: float, default: float = 0.0) -> float:
    return float(v) if math.isfinite(v) else default


def _published_age(age: float) -> float:
    """An age as published: at most MAX_AGE_S, and never negative. In real time a scan or
    tension sample can carry a stamp a fraction of a millisecond after this process's clock
    (-0.24 ms seen in `make run-robot`): it is the freshest there is, age 0, where a negative
    age made planning and control drop the whole state as malformed."""
    return min(max(age, 0.0), MAX_AGE_S)


class PerceptionNode(Node):
    main_task = "hybrid_state"

    def __init__(
        self,
        grid: OccupancyGrid,
        config: PerceptionConfig,
        model: ModelParams,
        initial_pose: tuple[float, float, float],
        person_guess: tuple[float, float] | None = None,
    ) -> None:
        super().__init__("perception")
        self.config = config
        self.model = model
        self.grid = grid
        self.localizer = Localizer(grid, config.localization, initial_pose)
        self.detector = PersonDetector(config.detection)
        self.tracker = PersonTracker(config.tracking, model.leash_length)
        if person_guess is not None:
            self.tracker.set_guess(*person_guess)
        self.tension = TensionFilter(config.hybrid.tension_time_constant)
        self.mode = ModeEstimator(model, config.hybrid)
        self.fix: LocalizationResult | None = None  # newest scan-match result
        self.gimbal_pan: float | None = None
        # Camera mount in the body frame, for pointing: a guess until the first depth frame
        # brings the real extrinsics.
        self.mount = (0.0, 0.0, 0.45)
        self.last_hybrid: HybridEstimate | None = None
        self.counts = {
            "scans": 0,
            "bad_scans": 0,
            "stale_scans": 0,
            "frames": 0,
            "bad_frames": 0,
            "frames_without_pose": 0,
            "detections": 0,
            "bad_tension": 0,
            "taut_updates": 0,
        }
        self.last_frame_problem = ""
        self.odom = (0.0, 0.0, 0.0)  # the newest state estimate's (x, y, yaw)
        self._last_scan: tuple[int, np.ndarray, tuple[float, float, float]] | None = None
        self.lidar_fault = ""  # why the newest scan was not used ("" when it was)
        self.visible = False  # the guided person was associated in the latest frame
        self.subscribe("state_estimator", self.on_state_estimator, check=state_estimator_check)
        self.subscribe("lidar_scan", self.on_scan, allow_nonfinite=True)
        self.subscribe("depth_image", self.on_depth)
        self.subscribe("leash_tension", self.on_tension, check=leash_tension_check)
        self.subscribe("gimbal_state", self.on_gimbal_state, check=gimbal_angles_check)
        rates = config.rates
        self.every(rates.hybrid_state, self.publish_hybrid, name="hybrid_state")
        self.every(rates.robot_pose_odom, self.publish_odom_pose, name="robot_pose_odom")
        self.every(rates.gimbal_command, self.publish_gimbal_and_person, name="gimbal")
        self.every(rates.map, self.publish_map, name="map")

    @classmethod
    def from_scenario(cls, scenario: Scenario, *, seed: int) -> PerceptionNode:
        del seed  # perception is deterministic given its inputs
        config = scenario.section("perception", PerceptionConfig)
        grid = OccupancyGrid.load(scenario.map_path)
        start = scenario.start
        return cls(
            grid,
            config,
            scenario.model,
            (start.x, start.y, start.theta),
            scenario.person_start_xy(),
        )

    # --- inputs ----------------------------------------------------------------------------
    def on_state_estimator(self, msg: state_estimator_lcmt) -> None:
        self.odom = (msg.p[0], msg.p[1], msg.rpy[2])
        self.localizer.on_odometry(self.now_utime(), *self.odom)

    def on_scan(self, msg: lidar_scan_lcmt) -> None:
        self.counts["scans"] += 1
        header = (msg.angle_min, msg.angle_increment, msg.range_max)
        if not msg.valid or not all(math.isfinite(v) for v in header):
            self.counts["bad_scans"] += 1
            self.last_error = "lidar_scan: flagged invalid or non-finite header"
            return
        ranges = np.asarray(msg.ranges, dtype=float)
        self.lidar_fault = self._stale_scan(msg.utime, ranges)
        if self.lidar_fault:  # never matched: the pose coasts on odometry and ages out
            self.counts["stale_scans"] += 1
            self.counts["bad_scans"] += 1
            self.last_error = f"lidar_scan: {self.lidar_fault}"
            return
        if ranges.size == 0 or not np.isfinite(ranges).all():
            # Still given to the localizer: NaN beams count as no return, and an empty scan
            # is a miss that lowers its status (lost after a few), not silence.
            self.counts["bad_scans"] += 1
        result = self.localizer.on_scan(msg.utime, ranges, *header)
        self.fix = result
        self.publish("robot_pose", self._pose_msg(result))

    def _stale_scan(self, utime: int, ranges: np.ndarray) -> str:
        """Why a scan is a stuck lidar's, "" if it is fresh: its stamp does not advance, or it
        is identical, beam for beam, to the last one although the robot moved (a live lidar's
        ranges carry noise and follow the motion; a stuck driver resends its last scan). Scans
        without a single return are the localizer's to judge (misses, then lost)."""
        last = self._last_scan
        if last is not None and utime <= last[0]:
            return "frozen: scan stamp not advancing"
        self._last_scan = (utime, ranges, self.odom)
        if last is None or last[1].shape != ranges.shape or not np.array_equal(last[1], ranges):
            return ""
        if not np.any(ranges > 0.0):
            return ""  # no return at all: a miss for the localizer, however often it repeats
        (x0, y0, yaw0), (x1, y1, yaw1) = last[2], self.odom
        moved = max(math.hypot(x1 - x0, y1 - y0), abs(math.remainder(yaw1 - yaw0, 2 * math.pi)))
        if moved < FROZEN_SCAN_MOTION:
            # A still robot in a noiseless world may well see the same scan again: no new
            # evidence either way, so the last scan's verdict stands (a stuck driver stays
            # named once the robot it stopped stands still).
            return self.lidar_fault
        return f"frozen: scan identical to the last one after {moved:.2f} m (or rad) of motion"

    def on_tension(self, msg: leash_tension_lcmt) -> None:
        if not msg.valid:
            self.counts["bad_tension"] += 1
            return
        self.tension.add(msg.utime, msg.tension)

    def on_gimbal_state(self, msg: gimbal_state_lcmt) -> None:
        if msg.valid:
            self.gimbal_pan = msg.pan

    def on_depth(self, msg: depth_image_lcmt) -> None:
        self.counts["frames"] += 1
        self.visible = False
        problem = self._process_frame(msg)
        if problem:
            self.counts["bad_frames"] += 1
            self.last_frame_problem = problem

    def _process_frame(self, msg: depth_image_lcmt) -> str:
        """Detect and track in one frame; returns what was wrong with it ("" if nothing)."""
        if not msg.valid:
            return "frame flagged invalid"
        try:
            camera = CameraIntrinsics(
                msg.width, msg.height, msg.fx, msg.fy, msg.cx, msg.cy, msg.depth_scale
            )
        except ValueError as exc:
            return f"bad intrinsics: {exc}"
        self.mount = (msg.mount_x, msg.mount_y, msg.mount_z)
        pose = self.localizer.pose_at(msg.utime)
        if pose.status == STATUS_LOST:
            self.counts["frames_without_pose"] += 1
            return ""
        robot = pose.pose
        floor = FloorFrame.from_gimbal(msg.pan, msg.tilt, self.mount)
        walls = mapped_wall_distance(self.grid, robot)
        result = self.detector.detect(bytes(msg.png), camera, floor, walls)
        if not result.ok:
            return result.status
        body = np.array([[d.x, d.y] for d in result.detections]).reshape(-1, 2)
        world = transform_points(robot, body) if len(body) else body
        self.counts["detections"] += len(world)
        fresh = self.tension.age(msg.utime) <= self.config.hybrid.tension_max_age
        tension = self.tension.value or 0.0
        taut_length = (
            self.tracker.taut_length(tension) if self.mode.mode == TAUT and fresh else None
        )
        self.visible = self.tracker.update(msg.utime, world, (robot[0], robot[1]), taut_length)
        taut = self.config.tracking.taut_measurement and taut_length is not None
        if taut and self.tracker.taut_update(msg.utime, robot[:2], tension):
            self.counts["taut_updates"] += 1
        return ""

    # --- outputs ---------------------------------------------------------------------------
    def _pose_msg(self, r: LocalizationResult) -> robot_pose_lcmt:
        msg = robot_pose_lcmt()
        msg.utime = r.utime
        msg.x, msg.y, msg.theta = r.x, r.y, r.theta
        msg.cov = [float(v) for v in np.asarray(r.cov, dtype=float).ravel()]
        msg.quality = r.quality
        msg.status = r.status
        msg.reason = r.reason
        msg.valid = r.status != STATUS_LOST and all(math.isfinite(v) for v in r.pose)
        return msg

    def publish_odom_pose(self) -> None:
        self.publish("robot_pose_odom", self._pose_msg(self.localizer.pose_at(self.now_utime())))

    def estimate(self) -> HybridEstimate:
        now = self.now_utime()
        pose = self.localizer.pose_at(now)
        person = self.tracker.estimate(now)
        return hybrid_estimate(
            now,
            pose.pose,
            pose.status == STATUS_OK,
            self.fix.utime if self.fix is not None and self.fix.status == STATUS_OK else None,
            (person.x, person.y),
            person.track_state in (TRACKING, COASTING),
            person.age,
            self.tension,
            self.mode,
            self.model,
            self.config.hybrid,
        )

    def publish_hybrid(self) -> None:
        est = self.estimate()
        self.last_hybrid = est
        msg = hybrid_state_lcmt()
        msg.utime = est.utime
        msg.x, msg.y, msg.theta = _finite(est.x), _finite(est.y), _finite(est.theta)
        msg.phi, msg.l = _finite(est.phi), _finite(est.l)
        msg.mode = est.mode
        msg.tension = _finite(est.tension)
        msg.tension_age = _published_age(est.tension_age)
        msg.pose_age = _published_age(est.pose_age)
        msg.person_age = _published_age(est.person_age)
        msg.valid = est.valid
        self.publish("hybrid_state", msg)

    def publish_gimbal_and_person(self) -> None:
        now = self.now_utime()
        person = self.tracker.estimate(now)
        human = human_state_lcmt()
        human.utime = now
        human.x, human.y = _finite(person.x), _finite(person.y)
        human.vx, human.vy = _finite(person.vx), _finite(person.vy)
        human.cov = [_finite(float(v), 1e6) for v in person.cov.ravel()]
        human.visible = person.age == 0.0 or (person.age <= 1.5 / self.config.rates.gimbal_command)
        human.track_state = person.track_state
        human.age = _published_age(person.age)
        human.valid = person.track_state in (TRACKING, COASTING)
        self.publish("human_state", human)

        pose = self.localizer.pose_at(now)
        cfg = self.config.gimbal
        usable = person.track_state != LOST and math.isfinite(person.x)
        if usable and pose.status != STATUS_LOST:
            ahead = self.tracker.estimate(now + round(cfg.lookahead * 1e6))
            pan, tilt = aim_at(pose.pose, (ahead.x, ahead.y), self.mount, cfg, self.gimbal_pan)
        else:
            sweep = person.track_state == LOST or person.track_state == NONE
            last = self.tracker.last_position() if person.track_state == LOST else None
            centre = None
            if last is not None and pose.status != STATUS_LOST:  # where the person was seen
                centre = aim_at(pose.pose, last, self.mount, cfg, self.gimbal_pan)
            pan, tilt = search_pattern(self.now(), cfg, self.gimbal_pan, sweep, centre)
        cmd = gimbal_command_lcmt()
        cmd.utime = now
        cmd.pan, cmd.tilt = pan, tilt
        cmd.valid = True
        self.publish("gimbal_command", cmd)

    def publish_map(self) -> None:
        self.publish("map", self.grid.to_lcm(self.now_utime()))

    # --- health ----------------------------------------------------------------------------
    def state(self) -> int:
        est = self.last_hybrid
        if est is None:
            return NodeState.STARTING
        return NodeState.RUNNING if est.valid and not self.lidar_fault else NodeState.DEGRADED

    def _reason(self, est: HybridEstimate | None, track: int, now: int) -> str:
        """Why perception is degraded: a sensor fault first (the cause), then what the hybrid
        state lacks and, when the person is not tracked, what the tracker is doing."""
        parts = [f"lidar_scan: {self.lidar_fault}"] if self.lidar_fault else []
        if est is not None and not est.valid:
            if track in (TRACKING, COASTING):
                parts.append(est.reason)
            else:
                parts.append(f"{est.reason}: {self.tracker.describe(now)}")
        return "; ".join(parts)

    def status_detail(self) -> dict:
        now = self.now_utime()
        pose = self.localizer.pose_at(now)
        est = self.last_hybrid
        track = self.tracker.state(now)
        return {
            "localization": {
                "status": pose.status,
                "quality": round(pose.quality, 3),
                "reason": pose.reason,
                "bad_scans": self.localizer.bad_scans,
                "lidar_fault": self.lidar_fault,
            },
            "track_state": TRACK_STATE_NAMES[track],
            "person": self.tracker.describe(now),
            "tracker": {
                "associated": self.tracker.associated,
                "rejected": self.tracker.rejected,
                "out_of_order": self.tracker.out_of_order,
                "losses": self.tracker.losses,
                "reacquired": self.tracker.reacquired,
            },
            "hybrid_valid": bool(est.valid) if est else False,
            "hybrid_reason": est.reason if est else "starting",
            # What the terminal shows when degraded: why, and what the tracker is doing.
            "reason": self._reason(est, track, now),
            "mode": int(self.mode.mode),
            "last_frame_problem": self.last_frame_problem,
            **self.counts,
        }

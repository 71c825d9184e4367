"""Lidar localization on an occupancy-grid map, fused with drifting leg odometry (architecture
§1, issue 4). The perception node feeds it `state_estimator` odometry and lidar scans
and publishes `robot_pose` (scan rate) and `robot_pose_odom` (100 Hz, via `pose_at`).

Contract (the perception node relies on it):
- `Localizer(grid, config, initial_pose)`; `on_odometry(utime, x, y, yaw)` with the odometry
  pose in its own drifting frame; `on_scan(utime, ranges, angle_min, angle_increment,
  range_max) -> LocalizationResult` (range 0 / nan / inf = no return); `pose_at(utime)` = the
  latest fix carried forward by the odometry to `utime`.
- `LocalizationResult.status` follows `robot_pose_lcmt.status`: 0 ok, 1 initialising,
  2 degraded, 3 lost; `reason` says why it is not ok; `quality` is the fraction of returns
  that lie on mapped walls after matching [0, 1]. Bad input never raises.

Estimator: an iterated EKF whose measurement is the scan. The prediction composes the last fix
with the odometry increment since it (covariance grown with the distance and rotation
travelled); the update is the robust Gauss-Newton scan match of `perception.scan_matching`
with the prediction as a quadratic prior, so a corridor's unobservable direction stays on the
odometry instead of sliding. Initialisation and recovery from "lost" run the correlative search
(+-`search_xy`, +-`search_theta`) around the guess, refine its best candidates and accept only
a clear winner (quality >= `quality_ok`, and no distinct second hypothesis scoring within
`ambiguity_ratio`), so the localizer says "initialising"/"lost" instead of guessing.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field

import numpy as np

from domain.occupancy_map import OccupancyGrid
from domain.se2 import compose, inverse, wrap_angle
from perception.scan_matching import LikelihoodField, MatchResult, scan_to_points

STATUS_OK, STATUS_INITIALISING, STATUS_DEGRADED, STATUS_LOST = 0, 1, 2, 3

Pose = tuple[float, float, float]


@dataclass(frozen=True)
class LocalizationConfig:
    lidar_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)  # lidar in body frame [m, m, rad]
    expected_beams: int = 360  # beams per scan the sensor gives; 0 = accept any count
    range_min: float = 0.05  # returns closer than this are the robot itself [m]
    max_points: int = 360  # returns used per scan (evenly subsampled beyond) [-]
    min_points: int = 20  # fewer valid returns: no match, odometry only [-]
    field_clip: float = 0.5  # returns farther than this from every wall are outliers [m]
    kernel_scale: float = 0.05  # Cauchy kernel scale of the residuals [m]
    sigma_hit: float = 0.03  # range noise + map quantisation per return [m]
    beam_independence: float = 0.1  # fraction of returns counted as independent [-]
    inlier_distance: float = 0.08  # a return this close to a wall counts for quality [m]
    iterations: int = 10  # Gauss-Newton iterations per scan (stops earlier on convergence)
    quality_ok: float = 0.6  # quality at or above which a fix is "ok" [0, 1]
    quality_lost: float = 0.3  # below it a match is rejected [0, 1]
    lost_after_scans: int = 5  # consecutive scans without an accepted match -> lost
    search_xy: float = 0.8  # half-width of the initialisation/recovery search [m]
    search_theta: float = 0.6  # half-width of its rotation window [rad] (~34 deg)
    search_xy_step: float = 0.1  # translation step of the search [m]
    search_theta_step: float = 0.035  # rotation step of the search [rad] (~2 deg)
    search_sigma: float = 0.1  # width of the search's Gaussian score [m]
    search_candidates: int = 6  # best search hypotheses refined by Gauss-Newton [-]
    ambiguity_ratio: float = 0.9  # a distinct runner-up scoring this close: ambiguous [-]
    distinct_xy: float = 0.3  # hypotheses farther apart than this are distinct [m]
    distinct_theta: float = 0.17  # ... or than this [rad] (~10 deg)
    odom_sigma_xy: float = 0.005  # odometry noise per prediction [m]
    odom_drift_xy: float = 0.05  # odometry translation noise per metre travelled [m/m]
    odom_sigma_theta: float = 0.002  # odometry heading noise per prediction [rad]
    odom_drift_theta: float = 0.05  # heading noise per radian turned [rad/rad]
    odom_drift_theta_per_m: float = 0.02  # heading noise per metre travelled [rad/m]
    odom_buffer_s: float = 5.0  # odometry history kept for interpolation [s]
    odom_stale_s: float = 0.3  # odometry older than this at a query: degraded [s]
    initial_sigma_xy: float = 0.5  # covariance of the initial guess [m]
    initial_sigma_theta: float = 0.35  # [rad] (~20 deg)

    def __post_init__(self) -> None:
        if not 0.0 <= self.quality_lost <= self.quality_ok <= 1.0:
            raise ValueError("need 0 <= quality_lost <= quality_ok <= 1")
        if self.min_points < 3 or self.max_points < self.min_points:
            raise ValueError("need 3 <= min_points <= max_points")
        for name in ("field_clip", "kernel_scale", "sigma_hit", "search_xy_step"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be positive")


@dataclass(frozen=True)
class LocalizationResult:
    utime: int  # time the pose refers to [us]
    x: float  # [m], map frame
    y: float  # [m]
    theta: float  # [rad]
    cov: np.ndarray = field(compare=False)  # 3x3 covariance of (x, y, theta)
    quality: float  # scan-match quality [0, 1]
    status: int  # 0 ok, 1 initialising, 2 degraded, 3 lost
    reason: str  # why status is not ok ("" when ok)

    @property
    def pose(self) -> Pose:
        return (self.x, self.y, self.theta)


class _OdometryBuffer:
    """Recent odometry poses for interpolation at scan and query times."""

    def __init__(self, keep_s: float) -> None:
        self.keep_us = int(keep_s * 1e6)
        self.t: list[int] = []
        self.p: list[Pose] = []

    def add(self, utime: int, pose: Pose) -> None:
        if self.t and utime <= self.t[-1]:
            if utime == self.t[-1]:
                self.p[-1] = pose
            return  # out-of-order samples are dropped (odometry is monotonic)
        self.t.append(utime)
        self.p.append(pose)
        if utime - self.t[0] > 2 * self.keep_us:  # trim in batches, not every sample
            cut = bisect.bisect_left(self.t, utime - self.keep_us)
            del self.t[:cut], self.p[:cut]

    def at(self, utime: int) -> tuple[Pose, int] | None:
        """(interpolated pose, |utime - nearest sample time| [us]); clamps outside the range."""
        if not self.t:
            return None
        i = bisect.bisect_left(self.t, utime)
        if i <= 0:
            return self.p[0], self.t[0] - utime
        if i >= len(self.t):
            return self.p[-1], utime - self.t[-1]
        t0, t1 = self.t[i - 1], self.t[i]
        a = (utime - t0) / (t1 - t0)
        p0, p1 = self.p[i - 1], self.p[i]
        return (
            p0[0] + a * (p1[0] - p0[0]),
            p0[1] + a * (p1[1] - p0[1]),
            float(wrap_angle(p0[2] + a * wrap_angle(p1[2] - p0[2]))),
        ), 0


class Localizer:
    """Scan-to-map localization fused with odometry; see the module docstring."""

    def __init__(
        self,
        grid: OccupancyGrid,
        config: LocalizationConfig,
        initial_pose: tuple[float, float, float],
    ) -> None:
        self.config = config
        self.field = LikelihoodField(
            grid.occupied,
            grid.resolution,
            grid.origin,
            clip=config.field_clip,
            search_sigma=config.search_sigma,
        )
        self._odom = _OdometryBuffer(config.odom_buffer_s)
        # The fix: map pose, its covariance, the odometry pose at the same instant (None until
        # odometry arrives: the fix then stays put until it does).
        self._fix: Pose = tuple(float(v) for v in initial_pose)  # type: ignore[assignment]
        self._fix_cov = np.diag(
            [config.initial_sigma_xy**2, config.initial_sigma_xy**2, config.initial_sigma_theta**2]
        )
        self._fix_odom: Pose | None = None
        self._status = STATUS_INITIALISING
        self._reason = "waiting for the first scan match"
        self._quality = 0.0
        self._misses = 0  # consecutive scans without an accepted match
        self.bad_scans = 0  # scans flagged as bad input (count for the node's status)

    # --- inputs ----------------------------------------------------------------------------
    def on_odometry(self, utime: int, x: float, y: float, yaw: float) -> None:
        if not all(math.isfinite(v) for v in (x, y, yaw)):
            return  # a NaN odometry sample carries no motion information
        self._odom.add(int(utime), (float(x), float(y), float(yaw)))
        if self._fix_odom is None:
            self._fix_odom = (float(x), float(y), float(yaw))

    def on_scan(
        self,
        utime: int,
        ranges: np.ndarray,
        angle_min: float,
        angle_increment: float,
        range_max: float,
    ) -> LocalizationResult:
        cfg = self.config
        prior, prior_cov, odom_now = self._predict(utime)
        pts, problem = self._points(ranges, angle_min, angle_increment, range_max)
        if problem:
            self.bad_scans += 1
        if pts is None or len(pts) < cfg.min_points:
            return self._no_match(utime, prior, prior_cov, odom_now, problem or "too few returns")

        if self._status in (STATUS_INITIALISING, STATUS_LOST):
            found = self._global_match(pts, prior)
            if isinstance(found, str):
                return self._no_match(utime, prior, prior_cov, odom_now, found)
            match, cov = found, _covariance(found.information, np.zeros((3, 3)))
        else:
            info_prior = np.linalg.inv(prior_cov)
            match = self._refine(pts, prior, prior, info_prior)
            if match.inlier_fraction < cfg.quality_lost:
                return self._no_match(
                    utime,
                    prior,
                    prior_cov,
                    odom_now,
                    f"match quality {match.inlier_fraction:.2f} < {cfg.quality_lost}",
                )
            cov = _covariance(match.information, info_prior)

        quality = match.inlier_fraction * (0.5 if problem else 1.0)
        status, reason = STATUS_OK, ""
        if quality < cfg.quality_ok:
            status = STATUS_DEGRADED
            reason = problem or f"match quality {quality:.2f} < {cfg.quality_ok}"
        self._accept(match.pose, cov, odom_now, quality, status, reason)
        return self._result(utime, match.pose, cov)

    def pose_at(self, utime: int) -> LocalizationResult:
        """The latest fix carried to `utime` by the odometry increment since the fix."""
        pose, cov, _ = self._predict(utime)
        status, reason = self._status, self._reason
        near = self._odom.at(utime)
        if near is not None and near[1] > self.config.odom_stale_s * 1e6 and status == STATUS_OK:
            status, reason = STATUS_DEGRADED, "odometry stale"
        return LocalizationResult(
            int(utime), pose[0], pose[1], pose[2], cov, self._quality, status, reason
        )

    # --- steps -----------------------------------------------------------------------------
    def _predict(self, utime: int) -> tuple[Pose, np.ndarray, Pose | None]:
        """Prior at `utime`: fix ∘ (odometry increment since the fix), covariance grown."""
        cfg = self.config
        near = self._odom.at(utime)
        if near is None or self._fix_odom is None:
            return self._fix, self._fix_cov.copy(), None
        odom_now = near[0]
        delta = compose(inverse(self._fix_odom), odom_now)
        pose = compose(self._fix, delta)
        c, s = math.cos(self._fix[2]), math.sin(self._fix[2])
        # Jacobians of fix ∘ delta with respect to the fix and to delta.
        j_fix = np.array(
            [
                [1.0, 0.0, -s * delta[0] - c * delta[1]],
                [0.0, 1.0, c * delta[0] - s * delta[1]],
                [0.0, 0.0, 1.0],
            ]
        )
        j_delta = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        dist = math.hypot(delta[0], delta[1])
        sxy = cfg.odom_sigma_xy + cfg.odom_drift_xy * dist
        sth = (
            cfg.odom_sigma_theta
            + cfg.odom_drift_theta * abs(delta[2])
            + cfg.odom_drift_theta_per_m * dist
        )
        q = np.diag([sxy**2, sxy**2, sth**2])
        cov = j_fix @ self._fix_cov @ j_fix.T + j_delta @ q @ j_delta.T
        return pose, cov, odom_now

    def _points(
        self, ranges: np.ndarray, angle_min: float, angle_increment: float, range_max: float
    ) -> tuple[np.ndarray | None, str]:
        """Valid returns in the body frame, and what is wrong with the scan ("" if nothing)."""
        cfg = self.config
        try:
            r = np.asarray(ranges, dtype=np.float64).ravel()
        except (TypeError, ValueError):
            return None, "ranges are not numbers"
        if r.size == 0:
            return None, "empty scan"
        if not all(math.isfinite(v) for v in (angle_min, angle_increment, range_max)):
            return None, "scan geometry not finite"
        if range_max <= cfg.range_min or angle_increment == 0.0:
            return None, "scan geometry invalid"
        if abs(angle_increment) * (r.size - 1) > 2 * math.pi + 1e-6:
            return None, f"{r.size} beams x {angle_increment:.4f} rad exceed a full turn"
        problem = ""
        if cfg.expected_beams and r.size != cfg.expected_beams:
            problem = f"{r.size} beams, expected {cfg.expected_beams}"
        elif np.isnan(r).any():
            problem = f"{int(np.isnan(r).sum())} NaN ranges"
        pts = scan_to_points(
            r, angle_min, angle_increment, cfg.range_min, range_max, cfg.lidar_offset
        )
        if len(pts) > cfg.max_points:
            pts = pts[np.linspace(0, len(pts) - 1, cfg.max_points).astype(int)]
        if len(pts) == 0:
            return pts, problem or "no returns (all beyond range or missing)"
        return pts, problem

    def _refine(
        self, pts: np.ndarray, guess: Pose, prior: Pose | None, info: np.ndarray | None
    ) -> MatchResult:
        cfg = self.config
        return self.field.refine(
            pts,
            guess,
            prior=prior,
            prior_information=info,
            sigma=cfg.sigma_hit,
            kernel_scale=cfg.kernel_scale,
            inlier_distance=cfg.inlier_distance,
            information_scale=cfg.beam_independence,
            iterations=cfg.iterations,
        )

    def _global_match(self, pts: np.ndarray, guess: Pose) -> MatchResult | str:
        """Correlative search + refinement; a MatchResult for a clear winner, else why not."""
        cfg = self.config
        if not self.field.has_walls:
            return "map has no walls"
        cands = self.field.search(
            pts,
            guess,
            xy_window=cfg.search_xy,
            theta_window=cfg.search_theta,
            xy_step=cfg.search_xy_step,
            theta_step=cfg.search_theta_step,
            candidates=cfg.search_candidates,
        )
        refined = sorted(
            (self._refine(pts, pose, None, None) for pose, _ in cands),
            key=lambda m: -m.inlier_fraction,
        )
        if not refined:
            return "no search candidates"
        best = refined[0]
        if best.inlier_fraction < cfg.quality_ok:
            return f"no pose near the guess fits the scan (best {best.inlier_fraction:.2f})"
        for other in refined[1:]:
            d = math.hypot(other.pose[0] - best.pose[0], other.pose[1] - best.pose[1])
            dth = abs(wrap_angle(other.pose[2] - best.pose[2]))
            distinct = d > cfg.distinct_xy or dth > cfg.distinct_theta
            if distinct and other.inlier_fraction >= cfg.ambiguity_ratio * best.inlier_fraction:
                return (
                    f"ambiguous: hypotheses {d:.2f} m / {math.degrees(dth):.0f} deg apart "
                    f"score {best.inlier_fraction:.2f} and {other.inlier_fraction:.2f}"
                )
        # Polish the winner once more from its own refined pose (the search's step is coarse).
        return self._refine(pts, best.pose, None, None)

    def _accept(
        self,
        pose: Pose,
        cov: np.ndarray,
        odom_now: Pose | None,
        quality: float,
        status: int,
        reason: str,
    ) -> None:
        self._fix, self._fix_cov = pose, cov
        if odom_now is not None:
            self._fix_odom = odom_now
        self._quality, self._status, self._reason = quality, status, reason
        self._misses = 0

    def _no_match(
        self, utime: int, prior: Pose, prior_cov: np.ndarray, odom_now: Pose | None, why: str
    ) -> LocalizationResult:
        """No usable match: carry the odometry prediction, lower quality, escalate status."""
        self._misses += 1
        self._fix, self._fix_cov = prior, prior_cov
        if odom_now is not None:
            self._fix_odom = odom_now
        self._quality = 0.0
        if self._status == STATUS_INITIALISING:
            self._reason = f"initialising: {why}"
        elif self._status == STATUS_LOST or self._misses >= self.config.lost_after_scans:
            self._status, self._reason = STATUS_LOST, f"lost: {why}"
        else:
            self._status, self._reason = STATUS_DEGRADED, why
        return self._result(utime, prior, prior_cov)

    def _result(self, utime: int, pose: Pose, cov: np.ndarray) -> LocalizationResult:
        return LocalizationResult(
            int(utime),
            float(pose[0]),
            float(pose[1]),
            float(pose[2]),
            cov.copy(),
            float(self._quality),
            self._status,
            self._reason,
        )


def _covariance(scan_information: np.ndarray, prior_information: np.ndarray) -> np.ndarray:
    """Posterior covariance from the scan's and the prior's information; an unobservable
    direction (no prior, degenerate scan) gets a large but finite variance."""
    h = scan_information + prior_information + np.eye(3) * 1e-6
    return np.linalg.inv(h)

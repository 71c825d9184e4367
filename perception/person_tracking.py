"""Kalman tracking of the guided person in the map frame (issue 4; architecture §1).

filterpy's `KalmanFilter` with a constant-velocity model, state (x, y, vx, vy), white-
acceleration process noise. Each depth frame gives zero or more detections in the world frame;
only those consistent with the leash (within l0 + `leash_margin` of the robot) can be the guided
person. With a track, the detection inside the Mahalanobis gate that is nearest to the
prediction is associated; without one, the candidate nearest to the expected position (the
scenario's person start, or the last estimate) starts a tentative track, confirmed after
`confirm_hits` associations. Missed frames coast on the prediction; after `lost_after` without a
detection (or once the position is too uncertain) the track is lost and says so.

Beyond the paper: when the tension says the leash is taut, the person lies on the circle of
radius l0 around the robot, stretched by F / k (the leash and the person's arm give a little
under load; k = `leash_stiffness`, identified from distance vs tension on a taut log).
`taut_update` uses that as a pseudo-measurement (||p - r|| = l0 + F / k, linearised at the
prediction, as an EKF would), which removes most of the range error of the depth detections
while leaving the bearing to the camera.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from filterpy.kalman import KalmanFilter

from perception.config import TrackingConfig

NONE, TENTATIVE, TRACKING, COASTING, LOST = 0, 1, 2, 3, 4
TRACK_STATE_NAMES = ("none", "tentative", "tracking", "coasting", "lost")


@dataclass(frozen=True)
class PersonEstimate:
    utime: int  # time the estimate refers to [us]
    x: float  # [m], map frame
    y: float  # [m]
    vx: float  # [m/s]
    vy: float  # [m/s]
    cov: np.ndarray  # (4, 4) covariance of (x, y, vx, vy)
    track_state: int  # NONE .. LOST
    age: float  # time since the last associated detection [s]; inf if never

    @property
    def position_std(self) -> float:
        return math.sqrt(max(self.cov[0, 0], self.cov[1, 1]))


class PersonTracker:
    def __init__(self, config: TrackingConfig, leash_length: float) -> None:
        self.config = config
        self.leash_length = leash_length
        self.kf = KalmanFilter(dim_x=4, dim_z=2)
        self.kf.H = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])
        self.kf.R = np.eye(2) * config.measurement_std**2
        self.utime: int | None = None  # time of the filter's state
        self.last_detection_utime: int | None = None
        self.hits = 0
        self.started = False  # a track exists (tentative or better) and is not lost
        self.guess: tuple[float, float] | None = None
        self.associated = 0
        self.rejected = 0  # detections outside the leash or the gate
        self.out_of_order = 0

    # --- filter --------------------------------------------------------------------------
    def set_guess(self, x: float, y: float) -> None:
        """Where the person is expected before the first detection (the scenario's start)."""
        self.guess = (x, y)

    def _transition(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        f = np.eye(4)
        f[0, 2] = f[1, 3] = dt
        q1 = np.array([[dt**4 / 4, dt**3 / 2], [dt**3 / 2, dt**2]]) * self.config.accel_std**2
        q = np.zeros((4, 4))
        q[np.ix_([0, 2], [0, 2])] = q1
        q[np.ix_([1, 3], [1, 3])] = q1
        return f, q

    def _predict_to(self, utime: int) -> bool:
        """Advance the filter to `utime`; False (nothing done) for a time in its past."""
        if self.utime is None or not self.started:
            self.utime = utime
            return True
        dt = (utime - self.utime) * 1e-6
        if dt < 0:
            self.out_of_order += 1
            return False
        if dt > 0:
            f, q = self._transition(dt)
            self.kf.predict(F=f, Q=q)
            self._clamp_speed()
            self.utime = utime
        return True

    def _clamp_speed(self) -> None:
        v = float(np.hypot(self.kf.x[2, 0], self.kf.x[3, 0]))
        if v > self.config.max_speed:
            self.kf.x[2:, 0] *= self.config.max_speed / v

    def _start(self, utime: int, xy: np.ndarray) -> None:
        cfg = self.config
        self.kf.x = np.array([[xy[0]], [xy[1]], [0.0], [0.0]])
        self.kf.P = np.diag([cfg.initial_position_std**2] * 2 + [cfg.initial_velocity_std**2] * 2)
        self.utime = utime
        self.started = True
        self.hits = 1
        self.last_detection_utime = utime

    # --- measurements ----------------------------------------------------------------------
    def update(self, utime: int, detections: np.ndarray, robot_xy: tuple[float, float]) -> bool:
        """One camera frame at `utime` with (N, 2) world-frame detections; True if one of them
        was associated to the guided person."""
        cfg = self.config
        if self.started and self.state(utime) == LOST:
            # Re-acquire from scratch, near where the person was last believed to be.
            self.guess = (float(self.kf.x[0, 0]), float(self.kf.x[1, 0]))
            self.started = False
        if not self._predict_to(utime):
            return False
        dets = np.asarray(detections, dtype=float).reshape(-1, 2)
        dets = dets[np.isfinite(dets).all(axis=1)]
        near = np.hypot(dets[:, 0] - robot_xy[0], dets[:, 1] - robot_xy[1])
        leash_ok = near <= self.leash_length + cfg.leash_margin
        self.rejected += int((~leash_ok).sum())
        cand = dets[leash_ok]
        if not self.started:
            ref = self.guess if self.guess is not None else robot_xy
            if len(cand) == 0:
                return False
            d = np.hypot(cand[:, 0] - ref[0], cand[:, 1] - ref[1])
            k = int(np.argmin(d))
            if self.guess is not None and d[k] > cfg.init_max_distance + self._guess_slack():
                self.rejected += len(cand)
                return False
            self._start(utime, cand[k])
            self.associated += 1
            return True
        if len(cand) == 0:
            return False
        s_inv = np.linalg.inv(self.kf.H @ self.kf.P @ self.kf.H.T + self.kf.R)
        resid = cand - self.kf.x[:2, 0]
        d2 = np.einsum("ni,ij,nj->n", resid, s_inv, resid)
        k = int(np.argmin(d2))
        self.rejected += int((d2 > cfg.gate_chi2).sum())
        if d2[k] > cfg.gate_chi2:
            return False
        self.kf.update(cand[k])
        self._clamp_speed()
        self.hits += 1
        self.last_detection_utime = utime
        self.associated += 1
        return True

    def _guess_slack(self) -> float:
        """The guess only ages: once the robot has moved, allow anywhere on the leash."""
        return 0.0 if self.last_detection_utime is None else self.leash_length

    def taut_update(self, utime: int, robot_xy: tuple[float, float], tension: float) -> bool:
        """Pseudo-measurement ||p - robot|| = l0 + F / k (the leash is taut); True if applied."""
        if not self.started or self.state(utime) == LOST or not self._predict_to(utime):
            return False
        p = self.kf.x[:2, 0]
        r = p - np.asarray(robot_xy, dtype=float)
        dist = float(np.hypot(r[0], r[1]))
        if dist < 1e-3:
            return False
        h = np.zeros((1, 4))
        h[0, :2] = r / dist
        k = self.config.leash_stiffness
        length = self.leash_length + (max(tension, 0.0) / k if k > 0 else 0.0)
        # Linearised at the prediction: z_lin = length - h(x) + H x.
        z = np.array([length - dist + float((h @ self.kf.x)[0, 0])])
        self.kf.update(z, R=np.array([[self.config.taut_std**2]]), H=h)
        return True

    # --- queries -------------------------------------------------------------------------
    def state(self, utime: int) -> int:
        if not self.started:
            return LOST if self.last_detection_utime is not None else NONE
        cfg = self.config
        last = self.last_detection_utime
        age = 0.0 if last is None else (utime - last) * 1e-6
        std = math.sqrt(max(self.kf.P[0, 0], self.kf.P[1, 1]))
        if age > cfg.lost_after or std > cfg.lost_position_std:
            return LOST
        if self.hits < cfg.confirm_hits:
            return TENTATIVE
        return COASTING if age > cfg.coast_after else TRACKING

    def estimate(self, utime: int) -> PersonEstimate:
        """The track predicted to `utime` (the filter itself is not changed; a time before the
        filter's own gives the filter's state)."""
        state = self.state(utime)
        if self.utime is None or (not self.started and state == NONE):
            gx, gy = self.guess if self.guess is not None else (math.nan, math.nan)
            cov = np.diag([self.config.initial_position_std**2] * 2 + [1.0, 1.0])
            return PersonEstimate(utime, gx, gy, 0.0, 0.0, cov, state, math.inf)
        x, p = self.kf.x[:, 0].copy(), self.kf.P.copy()
        dt = (utime - self.utime) * 1e-6
        if dt > 0:
            f, q = self._transition(dt)
            x, p = f @ x, f @ p @ f.T + q
        age = (
            (utime - self.last_detection_utime) * 1e-6
            if self.last_detection_utime is not None
            else math.inf
        )
        return PersonEstimate(utime, x[0], x[1], x[2], x[3], p, state, age)

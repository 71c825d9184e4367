"""Kalman tracking of the guided person in the map frame (issue 4; architecture §1).

filterpy's `KalmanFilter` with a constant-velocity model, state (x, y, vx, vy), white-
acceleration process noise. Each depth frame gives zero or more detections in the world frame;
only those consistent with the leash can be the guided person: within l0 + `leash_margin` of
the robot, and, while the tension says the leash is taut, within `taut_gate` of the stretched
leash length l0 + F / k (so a door or cabinet at another distance can never take the track,
even while the person is hidden). With a track, the detection inside the Mahalanobis gate that
is nearest to the prediction is associated; without one, the candidate nearest to the expected
position (the scenario's person start, or the last estimate) starts a tentative track,
confirmed after `confirm_hits` associations. Missed frames coast on the prediction; after
`lost_after` without a detection (or once the position is too uncertain) the track is lost and
says so (`describe`). A lost track is re-acquired the same way, from the first detections
consistent with the leash, nearest to where the person was last seen and no farther from there
than they can have walked since (`reacquire_speed`). Detections seen beside the confirmed person
(a door, a cabinet) are remembered as clutter for `clutter_memory`, and none near them can
restart a lost track: what stood beside the person is not the person.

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
        self.clutter: list[tuple[int, float, float]] = []  # (utime, x, y) false detections
        self.losses = 0  # tracks lost
        self.reacquired = 0  # tracks restarted after a loss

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
    def update(
        self,
        utime: int,
        detections: np.ndarray,
        robot_xy: tuple[float, float],
        taut_length: float | None = None,
    ) -> bool:
        """One camera frame at `utime` with (N, 2) world-frame detections; True if one of them
        was associated to the guided person. `taut_length`: the leash is taut (fresh tension),
        stretched to this length [m] (see `taut_length`)."""
        cfg = self.config
        if self.started and self.state(utime) == LOST:
            # Re-acquire from scratch, near where the person was last believed to be.
            self.guess = (float(self.kf.x[0, 0]), float(self.kf.x[1, 0]))
            self.started = False
            self.losses += 1
        if not self._predict_to(utime):
            return False
        dets = np.asarray(detections, dtype=float).reshape(-1, 2)
        dets = dets[np.isfinite(dets).all(axis=1)]
        near = np.hypot(dets[:, 0] - robot_xy[0], dets[:, 1] - robot_xy[1])
        leash_ok = near <= self.leash_length + cfg.leash_margin
        if taut_length is not None:
            leash_ok &= np.abs(near - taut_length) <= cfg.taut_gate
        self.rejected += int((~leash_ok).sum())
        cand = dets[leash_ok]
        if not self.started:
            ref = self.guess if self.guess is not None else robot_xy
            cand = cand[~self._is_clutter(utime, cand)]
            if len(cand) == 0:
                return False
            d = np.hypot(cand[:, 0] - ref[0], cand[:, 1] - ref[1])
            k = int(np.argmin(d))
            if self.guess is not None and d[k] > cfg.init_max_distance + self._guess_slack(utime):
                self.rejected += len(cand)
                return False
            self._start(utime, cand[k])
            self.associated += 1
            self.reacquired += int(self.losses > 0)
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
        if self.hits >= cfg.confirm_hits:  # seen beside the confirmed person: not the person
            others = np.delete(cand, k, 0)
            # (not a piece of the person split off: that lies right beside them)
            others = others[np.hypot(*(others - cand[k]).T) > 2.0 * cfg.clutter_radius]
            self.clutter.extend((utime, float(x), float(y)) for x, y in others)
            del self.clutter[: -cfg.clutter_points]
        self.kf.update(cand[k])
        self._clamp_speed()
        self.hits += 1
        self.last_detection_utime = utime
        self.associated += 1
        return True

    def _is_clutter(self, utime: int, cand: np.ndarray) -> np.ndarray:
        """Per candidate: within `clutter_radius` of a false detection seen beside the tracked
        person in the last `clutter_memory` (a door or cabinet taken for a person)."""
        cfg = self.config
        oldest = utime - round(cfg.clutter_memory * 1e6)
        self.clutter = [c for c in self.clutter if c[0] >= oldest]
        if not self.clutter or len(cand) == 0:
            return np.zeros(len(cand), dtype=bool)
        pts = np.array([c[1:] for c in self.clutter])
        d = np.hypot(cand[:, None, 0] - pts[None, :, 0], cand[:, None, 1] - pts[None, :, 1])
        return d.min(axis=1) <= cfg.clutter_radius

    def _guess_slack(self, utime: int) -> float:
        """After a loss the person may have walked on from where they were last seen, at most
        at `reacquire_speed`; the scenario's start guess does not age."""
        if self.last_detection_utime is None:
            return 0.0
        return self.config.reacquire_speed * max(utime - self.last_detection_utime, 0) * 1e-6

    def taut_length(self, tension: float) -> float:
        """The taut leash's length l0 + F / k under `tension` [N]."""
        k = self.config.leash_stiffness
        return self.leash_length + (max(tension, 0.0) / k if k > 0 else 0.0)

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
        length = self.taut_length(tension)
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

    def describe(self, utime: int) -> str:
        """What the tracker is doing, for a person watching the status."""
        state = self.state(utime)
        if state == NONE:
            return "looking for the person"
        age = (
            math.inf
            if self.last_detection_utime is None
            else (utime - self.last_detection_utime) * 1e-6
        )
        if state == LOST:
            x, y = self.last_position() or (math.nan, math.nan)
            return f"person lost {age:.1f} s ago near ({x:.2f}, {y:.2f}); searching on the leash"
        if state == TENTATIVE:
            verb = "re-acquiring" if self.losses else "acquiring"
            return f"{verb} the person: {self.hits} of {self.config.confirm_hits} detections"
        return "tracking" if state == TRACKING else f"coasting {age:.1f} s without a detection"

    def last_position(self) -> tuple[float, float] | None:
        """Where the person was last believed to be (the filter's state, or the guess)."""
        if self.utime is not None and (self.started or self.last_detection_utime is not None):
            return float(self.kf.x[0, 0]), float(self.kf.x[1, 0])
        return self.guess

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

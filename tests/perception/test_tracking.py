"""Person tracking: coasting, loss after a timeout, gating against a second person, the
taut-leash pseudo-measurement, and the gimbal set-point that follows the track."""

from __future__ import annotations

import math

import numpy as np
import pytest

from perception.config import GimbalPointingConfig, TrackingConfig
from perception.gimbal_pointing import aim_at, nearest_pan, search_pattern
from perception.person_tracking import COASTING, LOST, NONE, TENTATIVE, TRACKING, PersonTracker

L0 = 1.2
DT = 1.0 / 15.0  # camera period [s]


def _us(t: float) -> int:
    return round(t * 1e6)


def _walk(t: float) -> tuple[np.ndarray, np.ndarray]:
    """Robot walking +x at 0.5 m/s with the person a leash length behind."""
    robot = np.array([0.5 * t, 0.0])
    return robot, robot - [L0, 0.0]


def _tracked(cfg: TrackingConfig | None = None, seconds: float = 2.0) -> PersonTracker:
    tr = PersonTracker(cfg or TrackingConfig(), L0)
    tr.set_guess(-L0, 0.0)
    for k in range(round(seconds / DT)):
        robot, person = _walk(k * DT)
        tr.update(_us(k * DT), person[None], tuple(robot))
    return tr


def test_track_starts_tentative_then_tracks_the_walking_person():
    tr = PersonTracker(TrackingConfig(), L0)
    tr.set_guess(-L0, 0.0)
    assert tr.state(0) == NONE
    robot, person = _walk(0.0)
    assert tr.update(0, person[None], tuple(robot))
    assert tr.state(0) == TENTATIVE
    tr = _tracked()
    t = round(2.0 / DT - 1) * DT
    est = tr.estimate(_us(t))
    assert est.track_state == TRACKING
    assert est.vx == pytest.approx(0.5, abs=0.1) and abs(est.vy) < 0.05
    assert math.hypot(est.x - _walk(t)[1][0], est.y) < 0.05


def test_coasting_through_missed_frames_then_lost_after_the_timeout():
    cfg = TrackingConfig()
    tr = _tracked(cfg)
    t_last = round(2.0 / DT - 1) * DT
    std_last = tr.estimate(_us(t_last)).position_std
    # No detections for a while: the prediction carries on at the walking speed.
    t = t_last + 0.5
    robot, person = _walk(t)
    tr.update(_us(t), np.zeros((0, 2)), tuple(robot))
    est = tr.estimate(_us(t))
    assert est.track_state == COASTING
    assert abs(est.x - person[0]) < 0.1  # coasted with the velocity, not frozen
    assert est.position_std > 1.5 * std_last
    t = t_last + cfg.lost_after + 0.1
    assert tr.estimate(_us(t)).track_state == LOST
    # It re-acquires a person on the leash, from scratch.
    robot, person = _walk(t)
    assert tr.update(_us(t), person[None], tuple(robot))
    assert tr.state(_us(t)) == TENTATIVE


def test_gating_rejects_a_second_person_far_from_the_leash():
    tr = _tracked()
    t = round(2.0 / DT) * DT
    robot, person = _walk(t)
    stranger = robot + np.array([0.0, 3.0])  # beyond l0 + margin from the robot
    near_stranger = robot + np.array([-0.2, 1.0])  # on the leash circle, far from the prediction
    rejected = tr.rejected
    assert tr.update(_us(t), np.array([stranger, near_stranger, person]), tuple(robot))
    assert tr.rejected == rejected + 2
    assert abs(tr.estimate(_us(t)).y) < 0.05  # the guided person, not a stranger
    # With only the strangers in view, nothing is associated: the track coasts.
    t += DT
    robot, _ = _walk(t)
    strangers = robot + np.array([[0.0, 3.0], [-0.2, 1.0]])
    assert not tr.update(_us(t), strangers, tuple(robot))


def test_first_fix_must_match_the_expected_person():
    tr = PersonTracker(TrackingConfig(), L0)
    tr.set_guess(-L0, 0.0)
    assert not tr.update(0, np.array([[0.0, 1.1]]), (0.0, 0.0))  # beside, not behind
    assert tr.state(0) == NONE
    assert tr.update(0, np.array([[0.0, 1.1], [-1.1, 0.1]]), (0.0, 0.0))
    assert tr.estimate(0).x == pytest.approx(-1.1)


def test_taut_pseudo_measurement_reduces_the_error():
    """Detections biased and noisy in range (as depth is): the taut-leash constraint pulls the
    estimate onto the leash circle and cuts the error."""
    rng = np.random.default_rng(0)
    errors = {}
    for taut in (False, True):
        tr = PersonTracker(TrackingConfig(), L0)
        tr.set_guess(-L0, 0.0)
        errs = []
        for k in range(150):
            t = k * DT
            robot = np.array([0.5 * t, 0.3 * math.sin(0.5 * t)])
            heading = np.array([0.5, 0.15 * math.cos(0.5 * t)])
            person = robot - L0 * heading / np.linalg.norm(heading)
            ray = (person - robot) / L0
            det = person + ray * (0.1 + 0.1 * rng.standard_normal()) + 0.02 * rng.standard_normal(2)
            tr.update(_us(t), det[None], tuple(robot))
            if taut:
                tr.taut_update(_us(t), tuple(robot), 0.0)
            est = tr.estimate(_us(t))
            if k > 30:
                errs.append(math.hypot(est.x - person[0], est.y - person[1]))
        errors[taut] = float(np.sqrt(np.mean(np.square(errs))))
    assert errors[True] < 0.5 * errors[False]
    assert errors[True] < 0.05


def test_gimbal_points_at_the_person_and_searches_behind_when_lost():
    cfg = GimbalPointingConfig()
    mount = (-0.1, 0.0, 0.45)
    pan, tilt = aim_at((0.0, 0.0, 0.0), (-1.2, 0.0), mount, cfg, current_pan=3.0)
    assert pan == pytest.approx(math.pi)
    assert tilt == pytest.approx(math.atan2(0.45 - cfg.aim_height, 1.1))  # < 0: looks up
    # The robot heading pi/2, person to its right-behind: pan in the robot frame.
    pan, _ = aim_at((0.0, 0.0, math.pi / 2), (1.0, -1.0), mount, cfg, current_pan=-2.0)
    assert pan == pytest.approx(math.atan2(-1.0, -1.0 + 0.1))
    # Near the back the pan stays on the side the gimbal is on instead of unwinding.
    limits, hold = (cfg.pan_min, cfg.pan_max), cfg.hold_past_limit
    assert nearest_pan(-3.1, 3.0, limits, hold) == pytest.approx(-3.1 + 2 * math.pi)
    assert nearest_pan(3.1, -3.0, limits, hold) == pytest.approx(3.1 - 2 * math.pi)
    assert nearest_pan(-2.5, 3.5, limits, hold) == pytest.approx(3.6)  # held at the travel's end
    # Out of view from the travel's end (a robot that circled its person, long_corridor):
    # unwound through the front to the equivalent within the travel, in both directions.
    assert nearest_pan(-1.86, 3.6, limits, hold) == pytest.approx(-1.86)
    assert nearest_pan(1.86, -3.6, limits, hold) == pytest.approx(1.86)
    # Lost: sweep about straight behind, held at the gimbal's travel (3.6 rad) while in view.
    pans = [search_pattern(t, cfg, math.pi, sweep=True)[0] for t in np.linspace(0, 4, 41)]
    assert min(pans) == pytest.approx(math.pi - cfg.sweep_amplitude, abs=0.01)
    assert max(pans) == pytest.approx(3.6)
    assert search_pattern(1.0, cfg, 3.0, sweep=False) == (pytest.approx(math.pi), cfg.home_tilt)

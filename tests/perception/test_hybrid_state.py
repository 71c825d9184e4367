"""Hybrid state geometry (phi, l from robot and person positions; the inverse of
domain.model.person_position), the mode estimate with hysteresis, and validity."""

from __future__ import annotations

import math

import numpy as np
import pytest

from domain.model import SLACK, TAUT, ModelParams, Q, person_position
from perception.config import HybridConfig
from perception.hybrid_state import (
    ModeEstimator,
    TensionFilter,
    hybrid_estimate,
    leash_coordinates,
)

MODEL = ModelParams()
CFG = HybridConfig()


def test_phi_and_l_of_simple_configurations():
    # Person straight behind a robot heading +x: phi = 0, l = distance.
    assert leash_coordinates((0.0, 0.0, 0.0), (-1.2, 0.0)) == pytest.approx((0.0, 1.2))
    # Person on the robot's right (heading +x, person at -y): psi = +pi/2, phi = -pi/2.
    phi, l = leash_coordinates((0.0, 0.0, 0.0), (0.0, -1.0))
    assert (phi, l) == pytest.approx((-math.pi / 2, 1.0))
    # Robot heading +y, person behind it at -y: phi = 0 again.
    assert leash_coordinates((1.0, 2.0, math.pi / 2), (1.0, 1.0)) == pytest.approx((0.0, 1.0))


def test_round_trip_with_the_model_person_position():
    rng = np.random.default_rng(4)
    for _ in range(200):
        q = Q(
            *rng.uniform(-5, 5, 2),
            rng.uniform(-math.pi, math.pi),
            rng.uniform(-3, 3),
            rng.uniform(0.5, MODEL.leash_length),
        )
        xh, yh = person_position(q)
        phi, l = leash_coordinates((q.x, q.y, q.theta), (xh, yh))
        assert l == pytest.approx(q.l, abs=1e-9)
        assert math.remainder(phi - q.phi, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)
        back = person_position(Q(q.x, q.y, q.theta, phi, l))
        assert back == pytest.approx((xh, yh), abs=1e-9)


def test_mode_has_hysteresis_and_needs_the_geometry():
    mode = ModeEstimator(MODEL, CFG)
    f_bar, h = MODEL.f_bar, CFG.hysteresis
    assert mode.update(f_bar + 0.5 * h, 1.2) == SLACK  # inside the band: stays slack
    assert mode.update(f_bar + 1.5 * h, 1.2) == TAUT
    assert mode.update(f_bar - 0.5 * h, 1.2) == TAUT  # inside the band: stays taut
    assert mode.update(f_bar - 1.5 * h, 1.2) == SLACK
    assert mode.update(40.0, 0.7) == SLACK  # pulled hard but the person is close: not taut
    assert mode.update(40.0, 1.15) == TAUT
    assert mode.update(40.0, 0.8) == SLACK  # the person came close: slack
    assert mode.update(None, 1.2) == SLACK  # no fresh tension: never claim taut


def test_tension_filter_smooths_and_ages():
    f = TensionFilter(0.05)
    assert f.age(0) == math.inf
    f.add(0, 0.0)
    for k in range(1, 6):
        f.add(k * 10_000, 20.0)  # 100 Hz step to 20 N
    assert 0.0 < f.value < 20.0
    assert f.value == pytest.approx(20.0 * (1 - math.exp(-0.05 / 0.05)), rel=1e-6)
    assert f.age(100_000) == pytest.approx(0.05)
    f.add(110_000, float("nan"))  # ignored
    assert math.isfinite(f.value) and f.age(110_000) == pytest.approx(0.06)


def _estimate(*, pose_ok=True, person_ok=True, tension_utime=990_000, person=(-1.0, 0.0)):
    f = TensionFilter(0.05)
    f.add(tension_utime, 30.0)
    return hybrid_estimate(
        1_000_000,
        (0.0, 0.0, 0.0),
        pose_ok,
        950_000,
        person,
        person_ok,
        0.05,
        f,
        ModeEstimator(MODEL, CFG),
        MODEL,
        CFG,
    )


def test_valid_only_with_pose_person_and_fresh_tension():
    est = _estimate()
    assert est.valid and est.reason == ""
    assert est.mode == SLACK  # 30 N but the person is 1.0 m away: geometry says slack
    assert est.l == pytest.approx(1.0) and est.phi == pytest.approx(0.0)
    assert est.pose_age == pytest.approx(0.05) and est.tension_age == pytest.approx(0.01)
    taut = _estimate(person=(-1.25, 0.0))
    assert taut.mode == TAUT and taut.l == pytest.approx(1.25)  # trailing: where it is
    assert _estimate(person=(-1.15, 0.0)).l == MODEL.leash_length  # taut: at least l0
    assert not _estimate(pose_ok=False).valid
    assert "person" in _estimate(person_ok=False).reason
    stale = _estimate(tension_utime=500_000)
    assert not stale.valid and "tension" in stale.reason and stale.mode == SLACK

"""Localization on the bundled paper_doorway map with synthetic scans (ray cast + noise +
drop-outs + an unmapped person) and drifting odometry: accuracy, recovery from a bad initial
guess, honest status when lost, and bad input that never raises."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from domain.occupancy_map import OccupancyGrid
from domain.se2 import compose, inverse
from evaluation.scan_synth import ANGLE_INCREMENT, ANGLE_MIN, RANGE_MAX, synthetic_scan
from perception.localization import (
    STATUS_DEGRADED,
    STATUS_INITIALISING,
    STATUS_LOST,
    STATUS_OK,
    LocalizationConfig,
    Localizer,
)
from tests.conftest import SCENARIOS

START = (4.0, 4.7, 0.0)


@pytest.fixture(scope="module")
def grid() -> OccupancyGrid:
    return OccupancyGrid.load(SCENARIOS / "paper_doorway" / "map.yaml")


def _scan(loc: Localizer, utime: int, ranges: np.ndarray):
    return loc.on_scan(utime, ranges, ANGLE_MIN, ANGLE_INCREMENT, RANGE_MAX)


def _drifting_odometry(truth: list[tuple[float, float, float]]) -> list[tuple]:
    """Odometry that over-reads distance by 4 % and turns 0.3 deg per step too much."""
    odom = [(0.0, 0.0, 0.0)]
    for a, b in itertools.pairwise(truth):
        d = inverse(a)
        d = compose(d, b)
        odom.append(compose(odom[-1], (1.04 * d[0], 1.04 * d[1], d[2] + math.radians(0.3))))
    return odom


def _corridor_run(grid, loc, rng, *, person: bool, steps: int = 120):
    """Robot from the start room through the doorway along the corridor; returns errors."""
    truth = [
        (START[0] + 0.08 * k, START[1] + 0.15 * math.sin(k / 15), 0.15 * math.sin(k / 25))
        for k in range(steps)
    ]
    odom = _drifting_odometry(truth)
    errs, statuses, mahal = [], [], []
    for k, (t, o) in enumerate(zip(truth, odom, strict=True)):
        utime = k * 100_000
        loc.on_odometry(utime, *o)
        discs = ()
        if person:  # the guided person 1.2 m behind, radius 0.2 m
            discs = ((t[0] - 1.2 * math.cos(t[2]), t[1] - 1.2 * math.sin(t[2]), 0.2),)
        res = _scan(loc, utime, synthetic_scan(grid, t, rng, discs=discs))
        errs.append((math.hypot(res.x - t[0], res.y - t[1]), abs(res.theta - t[2])))
        statuses.append(res.status)
        e = np.array([res.x - t[0], res.y - t[1], res.theta - t[2]])
        mahal.append(float(e @ np.linalg.solve(res.cov, e)))
    return np.array(errs), statuses, np.array(mahal)


@pytest.mark.parametrize("person", [False, True])
def test_tracks_corridor_within_3cm_1deg(grid, person):
    rng = np.random.default_rng(1)
    loc = Localizer(grid, LocalizationConfig(), START)
    errs, statuses, mahal = _corridor_run(grid, loc, rng, person=person)
    assert all(s == STATUS_OK for s in statuses)
    assert errs[:, 0].max() < 0.03
    assert math.degrees(errs[:, 1].max()) < 1.0
    # The odometry alone drifts by far more than that (4 % of ~9.5 m), so the map did the work.
    # The covariance is not overconfident: the 99 % chi-square (3 dof) bound holds.
    assert np.mean(mahal < 11.34) > 0.95


def test_recovers_from_initial_guess_off_by_half_metre_and_20_deg(grid):
    rng = np.random.default_rng(2)
    for dx, dy, dth in ((0.5, 0.0, 20), (-0.35, 0.35, -20), (0.0, -0.5, 20)):
        guess = (START[0] + dx, START[1] + dy, math.radians(dth))
        loc = Localizer(grid, LocalizationConfig(), guess)
        loc.on_odometry(0, 0.0, 0.0, 0.0)
        res = _scan(loc, 0, synthetic_scan(grid, START, rng))
        assert res.status == STATUS_OK, res.reason
        assert math.hypot(res.x - START[0], res.y - START[1]) < 0.03
        assert abs(res.theta) < math.radians(1.0)


def test_far_wrong_guess_stays_initialising_not_confident(grid):
    """A guess 3 m off is outside the search window: no fix is claimed."""
    rng = np.random.default_rng(3)
    loc = Localizer(grid, LocalizationConfig(), (START[0] + 3.0, START[1], 0.0))
    loc.on_odometry(0, 0.0, 0.0, 0.0)
    for k in range(3):
        res = _scan(loc, k * 100_000, synthetic_scan(grid, START, rng))
        assert res.status == STATUS_INITIALISING
        assert res.quality == 0.0
        assert res.reason


def test_kidnapped_robot_becomes_lost_then_recovers(grid):
    rng = np.random.default_rng(4)
    cfg = LocalizationConfig()
    loc = Localizer(grid, cfg, START)
    loc.on_odometry(0, 0.0, 0.0, 0.0)
    assert _scan(loc, 0, synthetic_scan(grid, START, rng)).status == STATUS_OK
    # Carried 4 m down the corridor without odometry noticing.
    elsewhere = (12.0, 4.7, 0.0)
    statuses = []
    for k in range(1, cfg.lost_after_scans + 1):
        loc.on_odometry(k * 100_000, 0.0, 0.0, 0.0)
        res = _scan(loc, k * 100_000, synthetic_scan(grid, elsewhere, rng))
        statuses.append(res.status)
        assert res.status != STATUS_OK
        assert res.quality < cfg.quality_ok
    assert statuses[-1] == STATUS_LOST
    # Back where odometry thinks it is: the recovery search finds the map again.
    k = cfg.lost_after_scans + 1
    loc.on_odometry(k * 100_000, 0.0, 0.0, 0.0)
    res = _scan(loc, k * 100_000, synthetic_scan(grid, START, rng))
    assert res.status == STATUS_OK
    assert math.hypot(res.x - START[0], res.y - START[1]) < 0.03


def test_pose_at_propagates_the_fix_with_odometry(grid):
    rng = np.random.default_rng(5)
    loc = Localizer(grid, LocalizationConfig(), START)
    # Odometry frame rotated and shifted from the map (it starts wherever the robot booted).
    loc.on_odometry(0, 10.0, -3.0, 1.0)
    fix = _scan(loc, 0, synthetic_scan(grid, START, rng))
    assert fix.status == STATUS_OK
    # Move 0.3 m forward in the body frame over 50 ms of 500 Hz odometry.
    for i in range(1, 26):
        a = 0.3 * i / 25
        loc.on_odometry(i * 2000, 10.0 + a * math.cos(1.0), -3.0 + a * math.sin(1.0), 1.0)
    p = loc.pose_at(50_000)
    assert p.utime == 50_000
    assert p.pose == pytest.approx(compose(fix.pose, (0.3, 0.0, 0.0)), abs=1e-6)
    assert np.trace(p.cov) > np.trace(fix.cov)  # uncertainty grows without a scan
    half = loc.pose_at(25_000)  # interpolated between odometry samples
    assert half.pose == pytest.approx(compose(fix.pose, (0.15, 0.0, 0.0)), abs=1e-6)


def test_pose_at_with_stale_odometry_is_degraded(grid):
    rng = np.random.default_rng(11)
    loc = Localizer(grid, LocalizationConfig(), START)
    loc.on_odometry(0, 0.0, 0.0, 0.0)
    assert _scan(loc, 0, synthetic_scan(grid, START, rng)).status == STATUS_OK
    assert loc.pose_at(100_000).status == STATUS_OK
    stale = loc.pose_at(int(LocalizationConfig().odom_stale_s * 1e6) + 100_000)
    assert stale.status == STATUS_DEGRADED and "stale" in stale.reason


def test_lidar_offset_is_respected(grid):
    rng = np.random.default_rng(6)
    offset = (0.15, -0.05, math.radians(90))
    loc = Localizer(grid, LocalizationConfig(lidar_offset=offset), START)
    loc.on_odometry(0, 0.0, 0.0, 0.0)
    res = _scan(loc, 0, synthetic_scan(grid, START, rng, lidar_offset=offset))
    assert res.status == STATUS_OK
    assert math.hypot(res.x - START[0], res.y - START[1]) < 0.03
    assert abs(res.theta) < math.radians(1.0)


@pytest.mark.parametrize(
    "ranges, angle_increment, range_max",
    [
        (np.zeros(0), ANGLE_INCREMENT, RANGE_MAX),  # empty
        (np.zeros(360), ANGLE_INCREMENT, RANGE_MAX),  # all "no return"
        (np.full(360, RANGE_MAX), ANGLE_INCREMENT, RANGE_MAX),  # all max range
        (np.full(360, np.nan), ANGLE_INCREMENT, RANGE_MAX),  # all NaN
        (np.full(360, np.inf), ANGLE_INCREMENT, RANGE_MAX),
        (np.ones(360), float("nan"), RANGE_MAX),  # broken geometry
        (np.ones(360), 0.0, RANGE_MAX),
        (np.ones(720), ANGLE_INCREMENT, RANGE_MAX),  # more than a full turn
        (np.ones(360), ANGLE_INCREMENT, -1.0),
        (np.array(["a"] * 360), ANGLE_INCREMENT, RANGE_MAX),
    ],
)
def test_bad_scans_are_flagged_never_raise(grid, ranges, angle_increment, range_max):
    rng = np.random.default_rng(7)
    loc = Localizer(grid, LocalizationConfig(), START)
    loc.on_odometry(0, 0.0, 0.0, 0.0)
    good = _scan(loc, 0, synthetic_scan(grid, START, rng))
    res = loc.on_scan(100_000, ranges, ANGLE_MIN, angle_increment, range_max)
    assert res.status != STATUS_OK
    assert res.quality == 0.0
    assert res.reason
    # The pose is the odometry prediction (no motion here), not something made up.
    assert (res.x, res.y, res.theta) == pytest.approx((good.x, good.y, good.theta), abs=1e-9)
    assert np.all(np.isfinite(res.cov))
    assert loc.bad_scans >= 0


def test_partly_bad_scans_are_flagged_but_still_used(grid):
    """NaNs in some beams, or a 180-beam scan: matched on what is there, quality halved."""
    rng = np.random.default_rng(8)
    loc = Localizer(grid, LocalizationConfig(), START)
    loc.on_odometry(0, 0.0, 0.0, 0.0)
    _scan(loc, 0, synthetic_scan(grid, START, rng))
    r = synthetic_scan(grid, START, rng)
    r[::7] = np.nan
    res = _scan(loc, 100_000, r)
    assert "NaN" in res.reason and res.quality <= 0.5
    assert math.hypot(res.x - START[0], res.y - START[1]) < 0.03
    half = synthetic_scan(grid, START, rng)[::2]
    res = loc.on_scan(200_000, half, ANGLE_MIN, 2 * ANGLE_INCREMENT, RANGE_MAX)
    assert "180 beams" in res.reason and res.quality <= 0.5
    assert math.hypot(res.x - START[0], res.y - START[1]) < 0.03
    assert loc.bad_scans == 2


def test_short_scan_with_few_returns_is_degraded_not_lost(grid):
    rng = np.random.default_rng(9)
    cfg = LocalizationConfig()
    loc = Localizer(grid, cfg, START)
    loc.on_odometry(0, 0.0, 0.0, 0.0)
    _scan(loc, 0, synthetic_scan(grid, START, rng))
    r = synthetic_scan(grid, START, rng)
    r[cfg.min_points - 5 :] = 0.0  # only a handful of returns
    res = _scan(loc, 100_000, r)
    assert res.status not in (STATUS_OK, STATUS_LOST)
    res = _scan(loc, 200_000, synthetic_scan(grid, START, rng))
    assert res.status == STATUS_OK


def test_nan_odometry_is_ignored(grid):
    rng = np.random.default_rng(10)
    loc = Localizer(grid, LocalizationConfig(), START)
    loc.on_odometry(0, 0.0, 0.0, 0.0)
    loc.on_odometry(1000, float("nan"), 0.0, 0.0)
    res = _scan(loc, 2000, synthetic_scan(grid, START, rng))
    assert res.status == STATUS_OK
    assert np.all(np.isfinite(loc.pose_at(3000).cov))


def test_config_validation():
    with pytest.raises(ValueError):
        LocalizationConfig(quality_ok=0.2, quality_lost=0.5)

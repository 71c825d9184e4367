"""CARMEN loader and Kümmerle relations metric on a short slice of the real Intel log (read
from ../shared/data/real, written to a temporary file, never copied into the repository)."""

from __future__ import annotations

import bz2
import itertools
import math

import numpy as np
import pytest

from domain.se2 import compose
from mapping.carmen import Relations, load_clf, load_relations, relations_error
from runtime.cli import UserError
from tests.conftest import SHARED_DATA

INTEL = SHARED_DATA / "lidar" / "intel.clf.bz2"
RELATIONS = SHARED_DATA / "lidar" / "intel.relations"
SLICE_LINES = 1200

pytestmark = pytest.mark.skipif(not INTEL.exists(), reason="real data not present")


@pytest.fixture(scope="module")
def slice_path(tmp_path_factory):
    path = tmp_path_factory.mktemp("carmen") / "intel_head.clf"
    with bz2.open(INTEL, "rt") as f:
        path.write_text("".join(itertools.islice(f, SLICE_LINES)))
    return path


def test_loads_flaser_lines(slice_path):
    lines = slice_path.read_text().splitlines()
    flaser = [ln.split() for ln in lines if ln.startswith("FLASER ")]
    log = load_clf(slice_path)
    assert len(log) == len(flaser) > 300
    assert log.skipped_lines == 0
    first = flaser[0]
    assert int(first[1]) == 180
    np.testing.assert_allclose(log.ranges[0][:3], [float(v) for v in first[2:5]])
    assert log.times[0] == pytest.approx(float(first[2 + 180 + 6]))
    np.testing.assert_allclose(log.odometry[5], [float(v) for v in flaser[5][185:188]])
    assert log.angle_min[0] == pytest.approx(-math.pi / 2)
    assert log.angle_min[0] + 179 * log.angle_increment[0] == pytest.approx(math.pi / 2)
    # ipc timestamps are not always in file order, but they are unique (the metric's keys).
    assert len(np.unique(log.times)) == len(log)
    # SICK's 81.83 m "no return" becomes 0 (no return), real ranges stay.
    assert all(((r == 0) | (r < 80)).all() for r in log.ranges)


def test_bz2_and_plain_agree_and_max_scans(slice_path):
    plain = load_clf(slice_path)
    packed = load_clf(INTEL, max_scans=len(plain))
    np.testing.assert_array_equal(plain.times, packed.times)
    np.testing.assert_array_equal(plain.odometry, packed.odometry)
    assert len(load_clf(INTEL, max_scans=10)) == 10


def test_malformed_lines_are_counted_and_skipped(tmp_path, slice_path):
    text = slice_path.read_text().splitlines()
    bad = tmp_path / "bad.clf"
    good_count = len(load_clf(slice_path))
    bad.write_text(
        "\n".join(
            [
                *text[:50],
                "FLASER 180 1.0 2.0",
                "FLASER x y z",
                "FLASER 3 1 2 3 nan 0 0 0 0 0 1 h 0",
                *text[50:],
            ]
        )
    )
    log = load_clf(bad)
    assert log.skipped_lines == 3
    assert len(log) == good_count


@pytest.mark.parametrize("content", ["", "ODOM 0 0 0 0 0 0 1 h 0\n", "not a log\n"])
def test_log_without_scans_is_a_user_error(tmp_path, content):
    p = tmp_path / "empty.clf"
    p.write_text(content)
    with pytest.raises(UserError, match="no FLASER"):
        load_clf(p)
    with pytest.raises(UserError, match="cannot read"):
        load_clf(tmp_path / "missing.clf")


def test_relations_refer_to_flaser_timestamps(slice_path):
    log = load_clf(slice_path)
    rel = load_relations(RELATIONS)
    assert len(rel.t1) == 2984
    keys = {round(t * 1e6) for t in log.times}
    inside = [(a, b) for a, b in zip(rel.t1, rel.t2, strict=True) if round(a * 1e6) in keys]
    assert len(inside) > 10
    # The first relation in the file, by hand: 976052905.167303 -> 976052911.885496.
    assert rel.t1[0] == pytest.approx(976052905.167303, abs=1e-6)
    np.testing.assert_allclose(rel.delta[0], [-0.056990, -0.128430, -1.682210])


def test_metric_is_zero_for_the_reference_and_sees_a_known_error():
    rel = Relations(
        np.array([1.0, 2.0]),
        np.array([2.0, 3.0]),
        np.array([[1.0, 0.0, math.pi / 2], [0.5, 0.2, -0.1]]),
    )
    p1 = (3.0, -1.0, 0.3)
    p2 = compose(p1, tuple(rel.delta[0]))
    p3 = compose(p2, tuple(rel.delta[1]))
    poses = np.array([p1, p2, p3])
    times = np.array([1.0, 2.0, 3.0])
    zero = relations_error(times, poses, rel)
    assert zero["relations_used"] == 2
    assert zero["trans_mean_m"] == pytest.approx(0.0, abs=1e-12)
    assert zero["rot_mean_deg"] == pytest.approx(0.0, abs=1e-9)
    # Move the last pose 0.1 m along its own x axis and turn it by 2 deg: only relation 2 sees it.
    poses[2] = compose(p3, (0.1, 0.0, math.radians(2.0)))
    err = relations_error(times, poses, rel)
    assert err["trans_mean_m"] == pytest.approx(0.05, abs=1e-9)
    assert err["trans_std_m"] == pytest.approx(0.05, abs=1e-9)
    assert err["rot_mean_deg"] == pytest.approx(1.0, abs=1e-9)
    # Relations whose ends are not in the trajectory are left out, and counted.
    partial = relations_error(times[:2], poses[:2], rel)
    assert partial["relations_used"] == 1 and partial["relations_total"] == 2


def test_odometry_of_the_slice_scores_worse_than_nothing_moves(slice_path):
    """A sanity check on real data: odometry is closer to the truth than a frozen robot."""
    log = load_clf(slice_path)
    rel = load_relations(RELATIONS)
    odo = relations_error(log.times, log.odometry, rel)
    frozen = relations_error(log.times, np.zeros_like(log.odometry), rel)
    assert odo["relations_used"] == frozen["relations_used"] > 10
    assert odo["trans_mean_m"] < frozen["trans_mean_m"]


def test_bad_relations_files(tmp_path):
    p = tmp_path / "r.relations"
    p.write_text("1 2 3\n")
    with pytest.raises(UserError, match="expected 8"):
        load_relations(p)
    p.write_text("a b c d e f g h\n")
    with pytest.raises(UserError, match="not a relation"):
        load_relations(p)
    p.write_text("")
    with pytest.raises(UserError, match="no relations"):
        load_relations(p)

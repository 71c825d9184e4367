"""Mapping: pose-graph optimisation, scan-to-map SLAM on a synthetic LCM log of the
paper_doorway map and on a slice of the real Intel log, and the build_map command."""

from __future__ import annotations

import dataclasses
import itertools
import math
import subprocess
import sys

import lcm
import numpy as np
import pytest

from domain.occupancy_map import OccupancyGrid
from domain.se2 import compose, relative
from evaluation.scan_synth import ANGLE_INCREMENT, ANGLE_MIN, RANGE_MAX, synthetic_scan
from lcmtypes.lidar_scan_lcmt import lidar_scan_lcmt
from lcmtypes.state_estimator_lcmt import state_estimator_lcmt
from mapping.carmen import load_clf, load_relations, relations_error
from mapping.consistency import double_wall_share, offset_wall_share
from mapping.pose_graph import PoseGraph
from mapping.slam import (
    MappingConfig,
    MappingError,
    build_trajectory,
    match_closure,
    records_from_lcm_log,
    records_from_ranges,
    render_map,
    render_visits,
    scan_field,
    to_world,
    verify_closure,
)
from runtime.cli import UserError
from tests.conftest import ROOT, SCENARIOS, SHARED_DATA

INTEL = SHARED_DATA / "lidar" / "intel.clf.bz2"
ACES = SHARED_DATA / "lidar" / "aces.clf.bz2"
MIT = SHARED_DATA / "lidar" / "mit-csail.clf.bz2"
ACES_SEGMENT_BOUND_M = 0.05  # graph mapping's figure on all of ACES is 0.044 m
# Doubled walls: the ACES map at 0.036 m on its relations has 1.7 % (doors, furniture); an
# earlier one at 0.045 m 2.8 %, with half of that trajectory shifted 0.1 m 4.1 %, from raw
# odometry 6.4 %.
DOUBLE_WALL_BOUND = 0.035
START = (4.0, 4.7, 0.0)


def _square_graph(false_closures: list[tuple[int, int]]):
    """A 5 m square driven once as 40 noisy odometry steps, one true closure per side, and
    `false_closures` (i, j) pairs each claimed 1 m off the truth along the way: a plausible
    wrong match, well inside the closure search window. Returns the graph and the truth."""
    rng = np.random.default_rng(0)
    truth = [(0.0, 0.0, 0.0)]
    for k in range(40):
        truth.append(compose(truth[-1], (0.5, 0.0, math.pi / 2 if k % 10 == 9 else 0.0)))
    est = [truth[0]]
    for a, b in itertools.pairwise(truth):
        est.append(compose(est[-1], tuple(np.add(relative(a, b), rng.normal(0, 0.02, 3)))))
    g = PoseGraph()
    for p in est:
        g.add_node(p)
    info = np.diag([2500.0, 2500.0, 2500.0])
    for k in range(1, len(est)):
        g.add_edge(k - 1, k, relative(est[k - 1], est[k]), info)
    for k in range(10, len(truth), 10):
        g.add_edge(k - 10, k, relative(truth[k - 10], truth[k]), info, robust=True)
    for i, j in false_closures:
        g.add_edge(i, j, compose(relative(truth[i], truth[j]), (1.0, 0.0, 0.0)), info, robust=True)
    return g, np.array(truth)


def test_pose_graph_closes_a_loop_and_shrugs_off_a_wrong_closure():
    g, truth = _square_graph([])
    info = np.diag([2500.0, 2500.0, 2500.0])
    g.add_edge(3, 25, (5.0, 5.0, 1.0), info, robust=True)  # a wrong closure, far off
    before = np.abs(g.poses[:, :2] - truth[:, :2]).max()
    g.optimize()
    after = np.abs(g.poses[:, :2] - truth[:, :2]).max()
    assert before > 0.5
    assert after < 0.15
    assert g.poses[0] == pytest.approx(truth[0], abs=1e-6)  # the origin stays put


@pytest.mark.parametrize("false_closures", [[(2, 22)], [(2, 22), (3, 23)]])
def test_false_closures_are_switched_off_and_do_not_bend_the_graph(false_closures):
    bent, truth = _square_graph(false_closures)
    bent.optimize()  # the kernel alone
    g, _ = _square_graph(false_closures)
    g.optimize(outlier_chi2=MappingConfig().closure_outlier_chi2)
    err_kernel = np.abs(bent.poses[:, :2] - truth[:, :2]).max()
    err = np.abs(g.poses[:, :2] - truth[:, :2]).max()
    false_edges = range(g.num_edges - len(false_closures), g.num_edges)
    assert set(false_edges) <= set(g.dropped_edges)
    assert err < 0.2
    assert err < err_kernel


def _long_loop(cluster: list[int], false_closure: tuple[int, int], config: MappingConfig):
    """A 10 m square driven once as 160 steps of 0.25 m whose odometry turns 2 mrad per step
    too far (1.65 m off at the loop's end), with the mapper's edge noise; true closures from
    the keyframes `cluster` back to the first, and one false closure (i, j) that claims the
    drifted odometry is right. Returns the graph and the truth."""
    truth = [(0.0, 0.0, 0.0)]
    for k in range(160):
        truth.append(compose(truth[-1], (0.25, 0.0, math.pi / 2 if k % 40 == 39 else 0.0)))
    rng = np.random.default_rng(0)
    est = [truth[0]]
    for a, b in itertools.pairwise(truth):
        z = np.add(relative(a, b), (0.0, 0.0, 0.002)) + rng.normal(0, [0.005, 0.005, 0.001])
        est.append(compose(est[-1], tuple(z)))
    c = config
    g = PoseGraph(c.closure_cluster_min, c.closure_cluster_gap)
    for p in est:
        g.add_node(p)
    odo = np.diag([1 / c.edge_sigma_xy**2] * 2 + [1 / c.edge_sigma_theta**2])
    closure = np.diag([1 / c.closure_sigma_xy**2] * 2 + [1 / c.closure_sigma_theta**2])
    for k in range(1, len(est)):
        g.add_edge(k - 1, k, relative(est[k - 1], est[k]), odo)
    for j in cluster:
        g.add_edge(0, j, relative(truth[0], truth[j]), closure, robust=True)
    i, j = false_closure
    g.add_edge(i, j, relative(est[i], est[j]), closure, robust=True)
    return g, np.array(truth)


@pytest.mark.parametrize("cluster_min, corrected", [(3, True), (99, False)])
def test_closures_agreeing_on_a_long_loops_drift_are_kept_together(cluster_min, corrected):
    """Five closures agree on a 1.65 m correction: each alone starts far off, the kernel gives
    it no weight and it is switched off (MIT CSAIL's corridor was mapped twice so), unless the
    cluster is tried together; then the one false closure against it goes instead."""
    cfg = dataclasses.replace(MappingConfig(), closure_cluster_min=cluster_min)
    cluster = [148, 151, 154, 157, 160]
    g, truth = _long_loop(cluster, (4, 158), cfg)
    for _ in range(3):  # as the mapper optimises, every few keyframes
        g.optimize(iterations=cfg.optimize_iterations, outlier_chi2=cfg.closure_outlier_chi2)
    err = np.abs(g.poses[:, :2] - truth[:, :2]).max()
    true_edges, false_edge = set(range(160, 165)), 165
    if corrected:
        assert err < 0.1
        assert g.dropped_edges == [false_edge]
    else:
        assert err > 1.5
        assert set(g.dropped_edges) == true_edges


@pytest.mark.skipif(not ACES.exists(), reason="real data not present")
def test_closure_verifier_rejects_a_corridor_alias_on_real_data():
    """ACES, scans 400-440: 2.8 m along a straight corridor (odometry is good over so short a
    stretch). A submap of them; the scan from its middle, predicted 0.36 m / 6 deg off, is a
    closure to the right place; scans taken 2-11 m further along the same corridor, predicted
    at that place, fit it almost as well (90-96 % inliers) and must all be turned down."""
    cfg = MappingConfig()
    log = load_clf(ACES, max_scans=600)
    recs = records_from_ranges(
        log.times, log.ranges, log.angle_min, log.angle_increment, log.odometry, cfg
    )
    anchor = tuple(log.odometry[400])
    field = scan_field(
        [
            to_world(relative(anchor, tuple(log.odometry[i])), recs[i].points)
            for i in range(400, 440)
        ],
        cfg,
    )
    here = relative(anchor, tuple(log.odometry[420]))
    predicted = compose(here, (0.3, -0.2, 0.1))
    own = match_closure(field, recs[420].points, predicted, cfg)
    assert verify_closure(own, predicted, 30.0, cfg) == "accepted"
    assert math.dist(own.refined[0].pose[:2], here[:2]) < 0.05
    verdicts = {
        i: verify_closure(
            match_closure(field, recs[i].points, predicted, cfg), predicted, 30.0, cfg
        )
        for i in range(450, 590, 10)
    }
    assert all(v != "accepted" for v in verdicts.values()), verdicts


def _write_lcm_log(path, grid, rng, steps=160):
    """A run through the start room and doorway: 10 Hz scans, 50 Hz odometry (3 % scale
    error, heading creeping), the guided person in the scans. Returns the true poses."""
    truth, log = [], lcm.EventLog(str(path), "w", overwrite=True)
    odom = (0.0, 0.0, 0.0)
    prev = None
    for k in range(steps):
        t = (START[0] + 0.05 * k, START[1] + 0.2 * math.sin(k / 20), 0.2 * math.sin(k / 30))
        if prev is not None:
            d = relative(prev, t)
            odom = compose(odom, (1.03 * d[0], 1.03 * d[1], d[2] + 0.002))
        prev = t
        truth.append(t)
        utime = 1_000_000 + k * 100_000
        se = state_estimator_lcmt()
        se.p = [odom[0], odom[1], 0.3]
        se.rpy = [0.0, 0.0, odom[2]]
        for j in range(5):  # odometry a little before the scan too
            log.write_event(utime - 20_000 * (4 - j), "state_estimator", se.encode())
        scan = lidar_scan_lcmt()
        scan.utime = utime
        scan.angle_min, scan.angle_increment = ANGLE_MIN, ANGLE_INCREMENT
        scan.range_min, scan.range_max = 0.05, RANGE_MAX
        person = ((t[0] - 1.2 * math.cos(t[2]), t[1] - 1.2 * math.sin(t[2]), 0.2),)
        r = synthetic_scan(grid, t, rng, discs=person)
        scan.num_ranges = len(r)
        scan.ranges = r.tolist()
        scan.valid = True
        log.write_event(utime, "lidar_scan", scan.encode())
    log.close()
    return truth


@pytest.fixture(scope="module")
def grid():
    return OccupancyGrid.load(SCENARIOS / "paper_doorway" / "map.yaml")


@pytest.fixture(scope="module")
def sim_log(tmp_path_factory, grid):
    path = tmp_path_factory.mktemp("maplog") / "run.lcm"
    truth = _write_lcm_log(path, grid, np.random.default_rng(1))
    return path, truth


def test_maps_an_lcm_log_of_the_doorway(sim_log, grid, tmp_path):
    from apps.build_map import main

    path, truth = sim_log
    out = tmp_path / "built" / "map.yaml"
    assert main([str(path), "--out", str(out)]) == 0
    built = OccupancyGrid.load(out)
    traj = np.loadtxt(out.with_suffix(".csv"), delimiter=",", skiprows=1)
    assert len(traj) == len(truth)
    # The map frame is the first scan's pose: compare in the true map frame.
    est = np.array([compose(START, tuple(p)) for p in traj[:, 1:4]])
    err = np.hypot(est[:, 0] - np.array(truth)[:, 0], est[:, 1] - np.array(truth)[:, 1])
    odo = records_from_lcm_log(path, MappingConfig())
    odo_xy = np.array([compose(START, r.odometry)[:2] for r in odo])
    odo_err = np.hypot(*(odo_xy - np.array(truth)[:, :2]).T)
    # Odometry drifts by 1 m over the 8 m run; the scan matching keeps within 5 cm.
    assert odo_err.max() > 0.8
    assert err.max() < 0.05
    # Walls where the true map has them: occupied cells lie on true walls.
    rows, cols = np.nonzero(built.occupied)
    x, y = built.cell_center(rows, cols)
    wx, wy = x + START[0], y + START[1]
    assert len(wx) > 200
    near = grid.distance_at(wx, wy) < 0.1
    assert near.mean() > 0.9  # the person is not mapped (it moves with the robot)
    assert (~built.unknown & ~built.occupied).sum() > 1000  # free space was carved


def _out_and_back(grid, rng) -> tuple[list, np.ndarray]:
    """Scans from the start room into the corridor and back the same way, 10 Hz, 24 s; the
    true poses."""
    xs = np.concatenate((4.0 + 0.05 * np.arange(120), 4.0 + 0.05 * np.arange(120)[::-1]))
    poses = np.column_stack((xs, np.full_like(xs, START[1]), np.zeros_like(xs)))
    scans = [synthetic_scan(grid, tuple(p), rng) for p in poses]
    n = len(poses)
    cfg = MappingConfig()
    recs = records_from_ranges(
        0.1 * np.arange(n), scans, [ANGLE_MIN] * n, [ANGLE_INCREMENT] * n, poses, cfg
    )
    return recs, poses


def test_visits_at_true_poses_agree_and_a_shifted_return_does_not(grid):
    recs, poses = _out_and_back(grid, np.random.default_rng(2))
    cfg = MappingConfig()
    visits, spans = render_visits(recs, poses, cfg, visit_seconds=6.0)
    whole = render_map(recs, poses, cfg)
    assert len(visits) == 4
    frame = (whole.origin, whole.occupied.shape)
    assert all((v.origin, v.occupied.shape) == frame for v in visits)
    assert spans[0][0] == 0.0 and all(a[1] < b[0] for a, b in itertools.pairwise(spans))
    aligned = offset_wall_share(visits, spans, min_separation=6.0)
    assert aligned.pairs == 6 and aligned.compared > 500
    assert aligned.share < 0.02
    # The way back 0.2 m off across the corridor: the same walls seen beside themselves.
    shifted = poses.copy()
    shifted[120:, 1] += 0.2
    visits, spans = render_visits(recs, shifted, cfg, visit_seconds=6.0)
    off = offset_wall_share(visits, spans, min_separation=6.0)
    assert off.share > 10 * max(aligned.share, 0.01)
    assert np.median(np.abs(off.offsets)) == pytest.approx(0.2, abs=0.051)


def test_lcm_log_without_scans_is_a_user_error(tmp_path):
    p = tmp_path / "empty.lcm"
    log = lcm.EventLog(str(p), "w", overwrite=True)
    log.write_event(0, "other", b"123")
    log.close()
    with pytest.raises(MappingError, match="lidar_scan"):
        records_from_lcm_log(p, MappingConfig())


def _map_head(log_path, scans: int) -> tuple[dict, dict]:
    """Relations metric of our trajectory and of the raw odometry over a log's first scans."""
    log = load_clf(log_path, max_scans=scans)
    rel = load_relations(log_path.with_name(log_path.name.split(".")[0] + ".relations"))
    cfg = MappingConfig()
    recs = records_from_ranges(
        log.times, log.ranges, log.angle_min, log.angle_increment, log.odometry, cfg
    )
    res = build_trajectory(recs, cfg)
    return relations_error(res.times, res.poses, rel), relations_error(log.times, log.odometry, rel)


@pytest.mark.skipif(not INTEL.exists(), reason="real data not present")
def test_intel_slice_beats_odometry():
    ours, odo = _map_head(INTEL, 600)
    assert ours["relations_used"] == odo["relations_used"] > 30
    assert ours["trans_mean_m"] < 0.04
    assert ours["rot_mean_deg"] < odo["rot_mean_deg"]


@pytest.mark.slow
@pytest.mark.skipif(not ACES.exists(), reason="real data not present")
def test_aces_segment_maps_within_a_bound():
    """The first 1500 ACES scans (210 of its relations): out along the corridors and back."""
    ours, odo = _map_head(ACES, 1500)
    assert ours["relations_used"] == odo["relations_used"] > 200
    assert ours["trans_mean_m"] < ACES_SEGMENT_BOUND_M, (ours, odo)
    assert ours["trans_mean_m"] < odo["trans_mean_m"], (ours, odo)


@pytest.fixture(scope="module")
def mit_run():
    """The MIT CSAIL log's scans, our trajectory and the raw odometry."""
    log = load_clf(MIT)
    cfg = MappingConfig()
    recs = records_from_ranges(
        log.times, log.ranges, log.angle_min, log.angle_increment, log.odometry, cfg
    )
    return recs, build_trajectory(recs, cfg).poses, log.odometry


@pytest.fixture(scope="module")
def mit_double_walls(mit_run) -> tuple[float, float]:
    """Doubled-wall share of the MIT CSAIL map from our trajectory and from raw odometry."""
    recs, poses, odometry = mit_run
    cfg = MappingConfig()
    return (
        double_wall_share(render_map(recs, poses, cfg)),
        double_wall_share(render_map(recs, odometry, cfg)),
    )


@pytest.mark.slow
@pytest.mark.skipif(not MIT.exists(), reason="real data not present")
def test_mit_csail_map_has_far_fewer_double_walls_than_odometry(mit_double_walls):
    ours, odometry = mit_double_walls
    assert ours < 0.6 * odometry


@pytest.mark.slow
@pytest.mark.skipif(not MIT.exists(), reason="real data not present")
@pytest.mark.xfail(
    strict=True,
    reason="known failure: the MIT CSAIL map has 9.6 % doubled walls (12-25; ACES 1.6 %), 61 % "
    "of them doubled within one 30 s visit (structure); walls seen offset between visits: 1.7 %",
)
def test_mit_csail_map_has_no_double_walls(mit_double_walls):
    """MIT CSAIL has no relations: its map must be consistent, no wall seen twice."""
    ours, _ = mit_double_walls
    assert ours < DOUBLE_WALL_BOUND


@pytest.mark.slow
@pytest.mark.skipif(not MIT.exists(), reason="real data not present")
def test_mit_csail_visits_see_a_misaligned_pass_beside_itself(mit_run):
    """The instrument on real data: MIT's own visits agree far more often than they see a
    wall beside itself (1.7 % of re-seen wall cells); the same log with a revisited sixth of
    it (scans 60-75 %, through the diagonal corridors) moved 0.2 m or turned 2 deg about its
    centre scores 8.5-9.4 % (measured)."""
    recs, poses, _ = mit_run
    cfg = MappingConfig()
    own = offset_wall_share(*render_visits(recs, poses, cfg))
    assert own.compared > 10_000
    assert own.coincident > 0.5 * own.compared
    i0, i1 = int(0.6 * len(poses)), int(0.75 * len(poses))
    centre = poses[i0:i1, :2].mean(axis=0)
    for dx, dth in ((0.2, 0.0), (0.0, math.radians(2))):
        moved = poses.copy()
        c, s = math.cos(dth), math.sin(dth)
        xy = moved[i0:i1, :2] - centre
        moved[i0:i1, :2] = xy @ np.array([[c, s], [-s, c]]) + centre + (dx, 0.0)
        moved[i0:i1, 2] += dth
        off = offset_wall_share(*render_visits(recs, moved, cfg))
        assert off.share > 3 * own.share, (dx, dth, off.share, own.share)


@pytest.mark.parametrize(
    "args, message",
    [
        (["/no/such/file.clf", "--out", "x.yaml"], "no such file"),
        ([str(ROOT / "README.md"), "--out", "x.txt"], "expected a .yaml"),
        ([str(ROOT / "README.md"), "--out", "x.yaml", "--resolution", "0"], "resolution"),
    ],
)
def test_build_map_bad_input(args, message):
    from apps.build_map import main

    with pytest.raises(UserError, match=message):
        main(args)


def test_build_map_exits_2_with_one_line(tmp_path):
    bad = tmp_path / "bad.clf"
    bad.write_text("garbage\n")
    proc = subprocess.run(
        [sys.executable, "-m", "apps.build_map", str(bad), "--out", str(tmp_path / "m.yaml")],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=60,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "no FLASER" in proc.stderr

"""Offline mapping (issue 4): graph SLAM with a scan-matching front end, from a CARMEN log or
an LCM log of a run, to a trajectory and a ROS map_server occupancy grid.

- Front end: each scan is matched (robust Gauss-Newton on the likelihood field of
  `perception.scan_matching`, odometry increment as the prior; a correlative search around
  the prior when the refinement explains too little) against the hits of the last
  `local_keyframes` keyframes. A scan that moved `keyframe_distance` / `keyframe_angle` becomes
  a keyframe: a pose-graph node tied to the previous one.
- Back end: every `submap_keyframes` keyframes form a submap; every `closure_every`-th keyframe
  is matched (correlative search over +-`closure_xy`, +-`closure_theta`, then Gauss-Newton)
  against older submaps near it. Each candidate is verified before it enters the graph
  (`verify_closure`: well explained, unambiguous across rotations and along corridors, and a
  correction the front end's drift over the loop could have made); the accepted ones become
  closure edges (Cauchy kernel), and `mapping.pose_graph` re-optimises and switches off the
  closures the optimised graph still contradicts, so one false closure cannot bend a map;
  switched-off closures that agree with each other in a cluster are tried again together,
  so that a long loop's drift is still corrected.
- Output: every scan's pose from its keyframe; the map from hits vs. free space (filled
  visible polygons) of the keyframes.

Measured with `python -m bench.slam` (Kümmerle et al. 2009 relations): see that benchmark
and the README for the figures on Intel and ACES. Why the field is unsigned here and the guided
person is masked: see `scan_field` and `records_from_ranges`.
"""

from __future__ import annotations

import itertools
import math
import time
from collections import OrderedDict
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from domain.errors import InputError
from domain.occupancy_map import OccupancyGrid
from domain.se2 import compose, inverse, relative, wrap_angle
from mapping.pose_graph import PoseGraph
from perception.scan_matching import LikelihoodField, MatchResult, scan_to_points
from runtime.lcm_log import iter_messages

Pose = tuple[float, float, float]


class MappingError(InputError):
    """Input the mapper cannot use (an unreadable or empty log); entry points report it as one
    line."""


@dataclass(frozen=True)
class MappingConfig:
    resolution: float = 0.05  # map cell size [m]
    range_min: float = 0.1  # closer returns are the robot [m]
    range_max: float = 30.0  # farther returns are not used [m]
    max_points: int = 360  # returns used per scan for matching [-]
    window: float = 20.0  # side of the matching window around the robot [m]
    keyframe_distance: float = 0.1  # a scan enters the map after this much motion [m]
    keyframe_angle: float = 0.1  # ... or this much rotation [rad]
    local_keyframes: int = 60  # keyframes in the front end's local map [-]
    submap_keyframes: int = 20  # keyframes per loop-closure submap [-]
    loop_closure: bool = True  # search older submaps and optimise the pose graph
    closure_every: int = 3  # try closures at every n-th keyframe [-]
    closure_min_gap: int = 80  # submaps this many keyframes back or older are candidates [-]
    closure_radius: float = 4.0  # submap centre within this of the keyframe [m]
    closure_candidates: int = 3  # nearest submaps tried per keyframe [-]
    closure_xy: float = 1.0  # closure search half-window [m]
    closure_theta: float = 0.35  # [rad] (20 deg)
    closure_quality: float = 0.8  # inlier fraction a closure needs [0, 1]
    closure_distinct_xy: float = 0.3  # a closure must fit better than shifted this far [m]
    closure_distinctness: float = 0.03  # ... by this share of its score [0, 1]
    closure_drift_xy: float = 0.2  # a closure may correct the estimate by at most this ... [m]
    closure_drift_rate: float = 0.03  # ... plus this per metre travelled round the loop [m/m]
    closure_drift_theta: float = 0.1  # ... and by this much heading ... [rad]
    closure_drift_theta_rate: float = 0.01  # ... plus this per metre round the loop [rad/m]
    closure_outlier_chi2: float = 16.3  # after optimising, a closure this far off is dropped [-]
    # Switched-off closures from one place to one older place (one anchor, keyframes at most
    # `closure_cluster_gap` apart) are tried again together, at full weight, when there are
    # `closure_cluster_min` of them (`mapping.pose_graph`) [-]
    closure_cluster_min: int = 3
    closure_cluster_gap: int = 10
    closure_sigma_xy: float = 0.05  # closure edge noise [m]
    closure_sigma_theta: float = 0.02  # [rad]
    edge_sigma_xy: float = 0.02  # front-end keyframe-to-keyframe edge noise [m]
    edge_sigma_theta: float = 0.01  # [rad]
    optimize_every: int = 10  # keyframes between optimisations when closures are pending
    optimize_iterations: int = 5  # Gauss-Newton iterations per optimisation
    field_clip: float = 0.3  # returns farther from the map than this are outliers [m]
    kernel_scale: float = 0.05  # Cauchy kernel scale [m]
    sigma_hit: float = 0.03  # per-return noise [m]
    beam_independence: float = 0.2  # fraction of returns counted as independent [-]
    odom_sigma_xy: float = 0.01  # odometry prior per scan [m]
    odom_drift_xy: float = 0.1  # ... per metre travelled [m/m]
    odom_sigma_theta: float = 0.01  # [rad]
    odom_drift_theta: float = 0.1  # per radian turned [rad/rad]
    rescue_quality: float = 0.6  # below this inlier fraction, search around the prior [0, 1]
    search_xy: float = 0.3  # rescue search half-window [m]
    search_theta: float = 0.2  # [rad]
    search_xy_step: float = 0.05  # [m]
    search_theta_step: float = 0.0175  # [rad] (1 deg)
    occupied_ratio: float = 0.3  # output map: hits / (hits + seen free) for a wall [-]
    occupied_min_hits: int = 2  # output map: at least this many hits [-]
    person_range: float = 1.8  # guided person's zone behind the robot: l0 + radii [m]
    person_half_angle: float = 0.8  # half-width of that zone around straight behind [rad]
    free_range: float = 12.0  # free space is carved along beams up to this range [m]


@dataclass(frozen=True)
class ScanRecord:
    time: float  # [s]
    points: np.ndarray  # (N, 2) returns in the robot frame [m]
    odometry: Pose  # odometry pose at the scan [m, m, rad]
    ranges: np.ndarray  # raw ranges (0 = none) for carving free space [m]
    angles: np.ndarray  # beam angles in the robot frame [rad]


@dataclass(frozen=True)
class MappingResult:
    times: np.ndarray  # (N,) [s]
    poses: np.ndarray  # (N, 3) estimated poses [m, m, rad]
    quality: np.ndarray  # (N,) inlier fraction of each match [0, 1]
    rescued: int  # scans that needed the correlative search
    closures: int  # loop-closure edges added to the pose graph
    dropped_closures: int  # of those, switched off as inconsistent with the rest
    closure_checks: dict[str, int]  # candidate closures by verdict ("accepted", "ambiguous", ...)
    seconds: float  # wall time of the matching [s]


def records_from_ranges(
    times: Iterable[float],
    ranges: Iterable[np.ndarray],
    angle_min: Iterable[float],
    angle_increment: Iterable[float],
    odometry: Iterable[Pose],
    config: MappingConfig,
    *,
    range_max: Iterable[float] | None = None,
    guided_person: bool = False,
) -> list[ScanRecord]:
    """Scan records from raw scans (range 0 / nan / inf = no return). `guided_person`: the
    scans come from the guide dog, whose person walks behind it on the leash; returns in the
    zone behind (`person_range`, `person_half_angle`) are dropped, because a person who
    follows the robot matches their own trail in the map and holds the pose back (measured on
    an 8 m corridor run: 0.17 m lag with them, 0.03 m without; tests/perception/test_mapping)."""
    out = []
    maxes = range_max if range_max is not None else itertools.repeat(config.range_max)
    for t, r, a0, da, od, rmax in zip(
        times, ranges, angle_min, angle_increment, odometry, maxes, strict=False
    ):
        r = np.asarray(r, dtype=np.float64)
        lim = min(config.range_max, float(rmax))
        ang = a0 + da * np.arange(r.size)
        with np.errstate(invalid="ignore"):
            keep = np.isfinite(r) & (r >= config.range_min) & (r < lim)
            if guided_person:
                behind = np.abs(wrap_angle(ang - math.pi)) < config.person_half_angle
                keep &= ~(behind & (r < config.person_range))
        r = np.where(keep, r, 0.0)
        pts = scan_to_points(r, a0, da, config.range_min, lim)
        out.append(
            ScanRecord(
                float(t),
                pts,
                tuple(float(v) for v in od),  # type: ignore[arg-type]
                r,
                ang,
            )
        )
    return out


def records_from_lcm_log(
    path: str | Path, config: MappingConfig, *, guided_person: bool = True
) -> list[ScanRecord]:
    """Scans of an LCM log (`lidar_scan`) with the `state_estimator` odometry interpolated at
    each scan; both timed by the log's event timestamps (one clock). A run of the stack has the
    guided person behind the robot (see `records_from_ranges`)."""
    path = Path(path)
    if not path.is_file():
        raise MappingError(f"{path}: no such file")
    scans, odom_t, odom_p = [], [], []
    for ev, m in iter_messages(path, ("lidar_scan", "state_estimator")):
        if ev.channel == "lidar_scan":
            if m.valid and m.num_ranges > 1:
                scans.append((ev.timestamp, m))
        else:
            odom_t.append(ev.timestamp)
            odom_p.append((m.p[0], m.p[1], m.rpy[2]))
    if not scans or not odom_t:
        raise MappingError(f"{path}: needs lidar_scan and state_estimator messages")
    ot = np.asarray(odom_t, dtype=np.float64)
    op = np.asarray(odom_p, dtype=np.float64)
    yaw = np.unwrap(op[:, 2])
    odo = [
        (
            float(np.interp(t, ot, op[:, 0])),
            float(np.interp(t, ot, op[:, 1])),
            float(wrap_angle(np.interp(t, ot, yaw))),
        )
        for t, _ in scans
    ]
    return records_from_ranges(
        [t * 1e-6 for t, _ in scans],
        [np.asarray(m.ranges) for _, m in scans],
        [m.angle_min for _, m in scans],
        [m.angle_increment for _, m in scans],
        odo,
        config,
        range_max=[m.range_max for _, m in scans],
        guided_person=guided_person,
    )


def scan_field(
    scans: list[np.ndarray],
    config: MappingConfig,
    center: tuple[float, float] | None = None,
    margin: float = 1.0,
) -> LikelihoodField:
    """Unsigned likelihood field of the hits of `scans` (world points), those within the
    window around `center` when given. Unsigned, because walls made of accumulated hits are
    several cells thick and a signed field pushes new returns to the band's edge, a bias that
    feeds back into the map (first 600 Intel scans: 0.077 m signed, 0.019 m unsigned).
    Joining neighbouring hits into wall segments was tried too: 0.020 vs 0.019 m on the first
    3000 Intel scans, no gain, so bare hits."""
    if center is not None:
        half = config.window / 2
        scans = [p[np.abs(p - np.asarray(center)).max(axis=1) < half] for p in scans]
    pts = np.vstack([p for p in scans if len(p)] or [np.zeros((1, 2))])
    res = config.resolution
    lo = pts.min(axis=0) - margin
    size = np.ceil((pts.max(axis=0) + margin - lo) / res).astype(int) + 1
    occ = np.zeros((size[1], size[0]), dtype=bool)
    cells = np.floor((pts - lo) / res).astype(np.int64)
    occ[cells[:, 1], cells[:, 0]] = True
    return LikelihoodField(
        occ, res, (float(lo[0]), float(lo[1])), clip=config.field_clip, signed=False
    )


def to_world(pose: Pose, pts: np.ndarray) -> np.ndarray:
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return pts @ np.array([[c, s], [-s, c]]) + np.array(pose[:2])


@dataclass
class _Submap:
    anchor: int  # graph node the submap's frame is attached to
    nodes: list[int]  # keyframe nodes inside it
    scans: list[np.ndarray]  # each keyframe's hits in the anchor's frame [m]
    center: np.ndarray  # mean keyframe position, anchor frame [m]


class ScanMapper:
    """Incremental SLAM: scan-to-local-map matching (front end), keyframes in a pose graph
    with loop closures against older submaps found by correlative search (back end)."""

    def __init__(self, config: MappingConfig) -> None:
        self.cfg = config
        self.graph = PoseGraph(config.closure_cluster_min, config.closure_cluster_gap)
        self.key_points: list[np.ndarray] = []  # body-frame hits of each keyframe node
        self.submaps: list[_Submap] = []
        self._open: list[int] = []  # nodes of the submap being filled
        self._fields: OrderedDict[int, LikelihoodField] = OrderedDict()  # LRU by submap
        self.pose: Pose = (0.0, 0.0, 0.0)
        self._last_odom: Pose | None = None
        self._local: LikelihoodField | None = None
        self._local_center = (math.inf, math.inf)
        self._dirty = True
        self._since_opt = 0
        self._pending_closures = 0
        self.closures = 0
        self.closure_checks: dict[str, int] = {}  # candidate closures by verdict
        self._path: list[float] = []  # per node: front-end path length from the start [m]
        self.rescued = 0
        self.scan_node: list[int] = []  # per scan: the keyframe node it is expressed from
        self.scan_rel: list[Pose] = []  # per scan: pose relative to that keyframe

    # --- front end -------------------------------------------------------------------------
    def add(self, rec: ScanRecord) -> float:
        """Match one scan; returns its match quality (0 when it could not be matched)."""
        cfg = self.cfg
        delta = (0.0, 0.0, 0.0)
        if self._last_odom is not None:
            delta = compose(inverse(self._last_odom), rec.odometry)
        self._last_odom = rec.odometry
        prior = compose(self.pose, delta)
        pts = rec.points
        if len(pts) > cfg.max_points:
            pts = pts[np.linspace(0, len(pts) - 1, cfg.max_points).astype(int)]
        quality = 0.0
        if self.key_points and len(pts) >= 10:
            field_ = self._local_field(prior)
            dist = math.hypot(delta[0], delta[1])
            sxy = cfg.odom_sigma_xy + cfg.odom_drift_xy * dist
            sth = cfg.odom_sigma_theta + cfg.odom_drift_theta * abs(delta[2])
            info = np.diag([1 / sxy**2, 1 / sxy**2, 1 / sth**2])
            match = _refine(field_, pts, prior, prior, info, cfg)
            if match.inlier_fraction < cfg.rescue_quality:
                self.rescued += 1
                for cand, _ in field_.search(
                    pts,
                    prior,
                    xy_window=cfg.search_xy,
                    theta_window=cfg.search_theta,
                    xy_step=cfg.search_xy_step,
                    theta_step=cfg.search_theta_step,
                    candidates=3,
                ):
                    other = _refine(field_, pts, cand, None, None, cfg)
                    if other.inlier_fraction > match.inlier_fraction:
                        match = other
            self.pose, quality = match.pose, match.inlier_fraction
        else:
            self.pose = prior
        last = len(self.graph.poses) - 1
        moved = last < 0
        if not moved:
            rel = relative(tuple(self.graph.poses[last]), self.pose)
            moved = (
                math.hypot(rel[0], rel[1]) > cfg.keyframe_distance
                or abs(rel[2]) > cfg.keyframe_angle
            )
        if moved and len(rec.points):
            self._add_keyframe(rec.points)
        last = len(self.graph.poses) - 1
        self.scan_node.append(last)
        self.scan_rel.append(relative(tuple(self.graph.poses[last]), self.pose))
        return quality

    def _local_field(self, prior: Pose) -> LikelihoodField:
        """Field of the last `local_keyframes` keyframes around the robot, rebuilt when the
        map changed or the robot left the middle of the window."""
        cfg = self.cfg
        far = math.hypot(prior[0] - self._local_center[0], prior[1] - self._local_center[1])
        if self._dirty or self._local is None or far > cfg.window / 4:
            first = max(0, len(self.key_points) - cfg.local_keyframes)
            scans = [
                to_world(tuple(self.graph.poses[n]), self.key_points[n])
                for n in range(first, len(self.key_points))
            ]
            self._local = scan_field(scans, cfg, center=(prior[0], prior[1]))
            self._local_center = (prior[0], prior[1])
            self._dirty = False
        return self._local

    def _add_keyframe(self, pts_body: np.ndarray) -> None:
        cfg = self.cfg
        node = self.graph.add_node(self.pose)
        self.key_points.append(pts_body)
        self._path.append(0.0)
        if node > 0:
            z = relative(tuple(self.graph.poses[node - 1]), self.pose)
            self.graph.add_edge(node - 1, node, z, self._odo_info)
            self._path[node] = self._path[node - 1] + math.hypot(z[0], z[1])
        self._dirty = True
        self._open.append(node)
        if len(self._open) >= cfg.submap_keyframes:
            self._close_submap()
        if cfg.loop_closure and node % cfg.closure_every == 0:
            self._find_closures(node, pts_body)
        self._since_opt += 1
        if self._pending_closures and self._since_opt >= cfg.optimize_every:
            self.optimize()

    @property
    def _odo_info(self) -> np.ndarray:
        c = self.cfg
        return np.diag([1 / c.edge_sigma_xy**2, 1 / c.edge_sigma_xy**2, 1 / c.edge_sigma_theta**2])

    # --- back end ----------------------------------------------------------------------
    def _close_submap(self) -> None:
        anchor = self._open[0]
        a = tuple(self.graph.poses[anchor])
        pts, centers = [], []
        for n in self._open:
            rel = relative(a, tuple(self.graph.poses[n]))
            pts.append(to_world(rel, self.key_points[n]))
            centers.append(rel[:2])
        self.submaps.append(_Submap(anchor, list(self._open), pts, np.mean(centers, axis=0)))
        self._open = []

    def _submap_field(self, k: int) -> LikelihoodField:
        if k in self._fields:
            self._fields.move_to_end(k)
            return self._fields[k]
        f = scan_field(self.submaps[k].scans, self.cfg)
        self._fields[k] = f
        if len(self._fields) > 64:
            self._fields.popitem(last=False)
        return f

    def _find_closures(self, node: int, pts_body: np.ndarray) -> None:
        """Match keyframe `node` against older submaps near it; verify each match (see
        `verify_closure`) and add the ones that pass as robust pose-graph edges."""
        cfg = self.cfg
        pose = tuple(self.graph.poses[node])
        near = []
        for k, sm in enumerate(self.submaps):
            if node - sm.nodes[-1] < cfg.closure_min_gap:
                continue
            rel = relative(tuple(self.graph.poses[sm.anchor]), pose)
            d = float(np.hypot(*(np.array(rel[:2]) - sm.center)))
            if d < cfg.closure_radius:
                near.append((d, k, rel))
        near.sort()
        pts = pts_body
        if len(pts) > cfg.max_points:
            pts = pts[np.linspace(0, len(pts) - 1, cfg.max_points).astype(int)]
        for _, k, rel in near[: cfg.closure_candidates]:
            match = match_closure(self._submap_field(k), pts, rel, cfg)
            anchor = self.submaps[k].anchor
            verdict = verify_closure(match, rel, self._path[node] - self._path[anchor], cfg)
            self.closure_checks[verdict] = self.closure_checks.get(verdict, 0) + 1
            if verdict != "accepted":
                continue
            c = cfg
            info = np.diag(
                [1 / c.closure_sigma_xy**2, 1 / c.closure_sigma_xy**2, 1 / c.closure_sigma_theta**2]
            )
            self.graph.add_edge(anchor, node, match.refined[0].pose, info, robust=True)
            self.closures += 1
            self._pending_closures += 1

    def optimize(self, iterations: int | None = None) -> None:
        """Optimise the graph, drop the closures it then contradicts, and re-optimise
        without them; the current pose follows its keyframe."""
        its = iterations or self.cfg.optimize_iterations
        last = len(self.graph.poses) - 1
        rel = relative(tuple(self.graph.poses[last]), self.pose) if last >= 0 else None
        self.graph.optimize(iterations=its, outlier_chi2=self.cfg.closure_outlier_chi2)
        if rel is not None:
            self.pose = compose(tuple(self.graph.poses[last]), rel)
        self._dirty = True
        self._since_opt = 0
        self._pending_closures = 0

    def trajectory(self) -> np.ndarray:
        """Every scan's pose from its keyframe's (optimised) pose."""
        return np.array(
            [
                compose(tuple(self.graph.poses[n]), r)
                for n, r in zip(self.scan_node, self.scan_rel, strict=True)
            ]
        )


@dataclass(frozen=True)
class ClosureMatch:
    """A keyframe's candidate fits to a submap."""

    refined: list[MatchResult]  # distinct correlative peaks refined by Gauss-Newton, best first
    distinctness: float  # best peak over the best shifted by `closure_distinct_xy` [0, 1]


def match_closure(
    field_: LikelihoodField, pts: np.ndarray, predicted: Pose, cfg: MappingConfig
) -> ClosureMatch:
    """Candidate fits of a keyframe's returns (body frame) to a submap's field: correlative
    search over +-`closure_xy` / +-`closure_theta` around `predicted`, each of its distinct
    peaks refined by Gauss-Newton; best (most inliers) first."""
    grid = field_.score_grid(
        pts,
        predicted,
        xy_window=cfg.closure_xy,
        theta_window=cfg.closure_theta,
        xy_step=0.1,
        theta_step=0.035,
        max_points=90,
    )
    refined = sorted(
        (_refine(field_, pts, c, None, None, cfg) for c, _ in grid.peaks(3)),
        key=lambda m: -m.inlier_fraction,
    )
    return ClosureMatch(refined, grid.distinctness(cfg.closure_distinct_xy))


def verify_closure(
    match: ClosureMatch, predicted: Pose, loop_length: float, cfg: MappingConfig
) -> str:
    """Why a candidate closure is not trusted, or "accepted". `predicted`: the graph's
    estimate of the keyframe in the submap's frame; `loop_length`: the front end's path
    between the two [m]. A closure must
    (1) explain the scan (`closure_quality` inliers);
    (2) be unambiguous: no fit nearly as good at another rotation, nor shifted by
        `closure_distinct_xy` (a corridor: the scan fits as well further along it; on ACES,
        scans taken 1-10 m further along a corridor scored within 1-2 % of their best fit
        shifted, a scan from that place 6 %);
    (3) agree with the front end's estimate over the loop within the drift that can build up
        over the loop's length (`closure_drift_*`: the largest corrections of closures on loops
        over 50 m were 1.8 % of the loop on Intel and 1.2 % on ACES; on ACES a group of closures
        1.05-1.4 m off after 13-25 m, 4-8 %, turned down at 3 % instead of 5 %: 0.0376 ->
        0.0362 m on its relations)."""
    refined = match.refined
    if not refined or refined[0].inlier_fraction < cfg.closure_quality:
        return "poor fit"
    best = refined[0]
    if match.distinctness < cfg.closure_distinctness:
        return "ambiguous"
    if any(
        (
            math.hypot(o.pose[0] - best.pose[0], o.pose[1] - best.pose[1]) > 0.3
            or abs(wrap_angle(o.pose[2] - best.pose[2])) > 0.17
        )
        and o.inlier_fraction > 0.95 * best.inlier_fraction
        for o in refined[1:]
    ):
        return "ambiguous"
    corr = relative(predicted, best.pose)
    if (
        math.hypot(corr[0], corr[1]) > cfg.closure_drift_xy + cfg.closure_drift_rate * loop_length
        or abs(corr[2]) > cfg.closure_drift_theta + cfg.closure_drift_theta_rate * loop_length
    ):
        return "beyond drift"
    return "accepted"


def build_trajectory(
    records: list[ScanRecord],
    config: MappingConfig,
    *,
    progress: Callable[[int, int], None] | None = None,
) -> MappingResult:
    """Run the mapper over `records` (a final optimisation closes the books); `progress` is
    called with (scans done, total) after each scan."""
    if not records:
        raise MappingError("no scans to map")
    start = time.perf_counter()
    mapper = ScanMapper(config)
    quality = np.zeros(len(records))
    for k, rec in enumerate(records):
        quality[k] = mapper.add(rec)
        if progress is not None:
            progress(k + 1, len(records))
    if config.loop_closure and mapper.closures:
        mapper.optimize(iterations=config.optimize_iterations * 2)
    return MappingResult(
        np.array([r.time for r in records]),
        mapper.trajectory(),
        quality,
        mapper.rescued,
        mapper.closures,
        len(mapper.graph.dropped_edges),
        dict(mapper.closure_checks),
        time.perf_counter() - start,
    )


def _refine(field_, pts, guess, prior, info, cfg: MappingConfig):
    return field_.refine(
        pts,
        guess,
        prior=prior,
        prior_information=info,
        sigma=cfg.sigma_hit,
        kernel_scale=cfg.kernel_scale,
        inlier_distance=cfg.field_clip / 3,
        information_scale=cfg.beam_independence,
    )


def render_map(
    records: list[ScanRecord], poses: np.ndarray, config: MappingConfig, name: str = "map"
) -> OccupancyGrid:
    """Occupancy grid from scans at their poses, trinary like map_saver: hits counted per cell;
    free space carved by filling each keyframe's visible polygon (cv2.fillPoly) stopped two
    cells short of each return, so a wall cell is not also counted as seen through."""
    keys = _keyframes(poses, config)
    return _render(records, poses, keys, config, _map_frame(records, poses, keys, config), name)


def render_visits(
    records: list[ScanRecord],
    poses: np.ndarray,
    config: MappingConfig,
    visit_seconds: float = 30.0,
) -> tuple[list[OccupancyGrid], list[tuple[float, float]]]:
    """The log cut into consecutive stretches of `visit_seconds` [s], each stretch's keyframes
    rendered alone (as `render_map`, in the frame of the whole map): the grids and their time
    spans, for `mapping.consistency.offset_wall_share`."""
    keys = _keyframes(poses, config)
    frame = _map_frame(records, poses, keys, config)
    t = np.array([records[i].time for i in keys])
    groups = np.floor((t - t[0]) / visit_seconds).astype(int)
    grids, spans = [], []
    for g in np.unique(groups):
        ks = [k for k, gk in zip(keys, groups, strict=True) if gk == g]
        grids.append(_render(records, poses, ks, config, frame, f"visit{g}"))
        spans.append((records[ks[0]].time, records[ks[-1]].time))
    return grids, spans


def _free_and_hit_points(
    record: ScanRecord, pose: np.ndarray, cfg: MappingConfig
) -> tuple[np.ndarray, np.ndarray]:
    """A keyframe's free-space polygon (each beam two cells short of its return) and its
    returns within `free_range`, in the world [m]."""
    x, y, th = pose
    res = cfg.resolution
    r = record.ranges
    a = record.angles + th
    valid = (r > 0) & (r < cfg.free_range)
    rf = np.where(valid, np.maximum(r - 2 * res, 0.0), np.where(r > 0, cfg.free_range, 0.0))
    hits = np.column_stack((x + r * np.cos(a), y + r * np.sin(a)))[valid]
    return np.column_stack((x + rf * np.cos(a), y + rf * np.sin(a))), hits


def _map_frame(
    records: list[ScanRecord], poses: np.ndarray, keys: list[int], cfg: MappingConfig
) -> tuple[np.ndarray, tuple[int, int]]:
    """Lower-left corner [m] and (height, width) [cells] holding every keyframe's returns."""
    pts = [poses[:, :2]]
    for i in keys:
        pts.extend(_free_and_hit_points(records[i], poses[i], cfg))
    allp = np.vstack(pts)
    lo = allp.min(axis=0) - 1.0
    w, h = (np.ceil((allp.max(axis=0) + 1.0 - lo) / cfg.resolution)).astype(int)
    return lo, (int(h), int(w))


def _render(
    records: list[ScanRecord],
    poses: np.ndarray,
    keys: list[int],
    cfg: MappingConfig,
    frame: tuple[np.ndarray, tuple[int, int]],
    name: str,
) -> OccupancyGrid:
    """The keyframes `keys` rendered into `frame` (lower-left corner, (height, width))."""
    res = cfg.resolution
    lo, shape = frame
    free = np.zeros(shape, dtype=np.int32)
    hits = np.zeros(shape, dtype=np.int32)
    mask = np.zeros(shape, dtype=np.uint8)
    for i in keys:
        fp, hp = _free_and_hit_points(records[i], poses[i], cfg)
        cells = np.floor((np.vstack((poses[i, :2], fp)) - lo) / res).astype(np.int32)
        mask[:] = 0
        cv2.fillPoly(mask, [cells.reshape(-1, 1, 2)], 1)
        free += mask
        hc = np.floor((hp - lo) / res).astype(np.int64)
        np.add.at(hits, (hc[:, 1], hc[:, 0]), 1)
    occupied = (hits >= cfg.occupied_min_hits) & (hits >= cfg.occupied_ratio * (hits + free))
    unknown = (free == 0) & ~occupied
    return OccupancyGrid(occupied, res, (float(lo[0]), float(lo[1])), unknown, name)


def _keyframes(poses: np.ndarray, cfg: MappingConfig) -> list[int]:
    keys = [0]
    for i in range(1, len(poses)):
        p, q = poses[keys[-1]], poses[i]
        if (
            math.hypot(q[0] - p[0], q[1] - p[1]) > cfg.keyframe_distance
            or abs(wrap_angle(q[2] - p[2])) > cfg.keyframe_angle
        ):
            keys.append(i)
    return keys


def write_trajectory(path: str | Path, result: MappingResult) -> Path:
    """CSV: time [s], x [m], y [m], theta [rad], match quality."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w") as f:
        f.write("time_s,x_m,y_m,theta_rad,quality\n")
        for t, p, q in zip(result.times, result.poses, result.quality, strict=True):
            f.write(f"{t:.6f},{p[0]:.5f},{p[1]:.5f},{p[2]:.6f},{q:.3f}\n")
    return path

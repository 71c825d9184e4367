"""Person detection in a depth frame by floor-plane clustering (issue 4; architecture §1: "depth-
camera person detection" on the gimbal). OpenCV + numpy, no learned weights.

Pipeline (each step is a few vectorised passes, so a 320x240 frame costs a few ms):
1. Subsample to at most `max_columns` columns and back-project with the intrinsics.
2. Map into the floor frame (x forward, y left, z up, floor at z = 0) with a `FloorFrame`: the
   gimbal and mount extrinsics of `depth_image_lcmt` (floor frame = body frame), a known floor
   plane in the camera frame (the real frames), a level camera at a known height, or a plane
   fitted by RANSAC.
3. Remove the floor and the ceiling (a height band), and, given the distance to mapped walls,
   the points near them (`map_clearance`). Those not on a wall's surface itself
   (`wall_surface`) are kept aside: beside a wall they are the body's side nearest to it, which
   step 5 adds back to the position of a person found next to them. Without that, a person
   passing a door jamb is placed up to 0.13 m away from it (measured on `paper_doorway`), and
   the planner, believing the person clear, pulls them into the jamb.
4. Accumulate the *visible surface* of the remaining points on a floor grid: each pixel
   contributes its footprint (z/fx)(z/fy), so the map does not depend on the distance and area
   thresholds are in m^2. Connected components (OpenCV) are objects; components longer than
   `max_group_extent` are walls. A component holding several surface peaks separated by a
   valley (people side by side, shoulder to shoulder) is split among its peaks (Voronoi on the
   grid); peaks joined by a ridge without a valley (a wall, a corner) stay one object.
5. Keep person-like pieces: visible surface, top height, a bottom near the floor, a footprint
   no wider than a person. A piece touching an image edge, or beside a nearer surface that
   hides part of it, is cut (`Detection.cut`, CUT_* bits). A cut only bounds what lies beyond:
   a cut top bounds the height from below, a cut bottom hides the feet, and a cut piece needs
   only a person's width of surface over the height it shows (the guide's low camera sees legs
   and hips at 0.4-1.5 m, cut by the top).
6. Reject flat vertical surfaces (doors, cabinets, partitions): a person's visible surface is
   curved. The piece's points are averaged in cells over the surface (which removes the depth
   noise), and a vertical plane fitted to the cell means (or two, meeting at a corner, as on a
   cabinet seen obliquely) explains them to within half the RMS a body's flattest part of that
   width would leave, plus the remaining noise (a short piece of a body is nearly flat too).
   The position is the surface centroid (with the points kept aside in step 3 within
   `beside_reach` of it) pushed `depth_bias` away from the camera, since the camera sees the
   front of the body, not its axis.

Bad frames (wrong size, non-finite values, nothing valid, undecodable PNG) give an empty result
with a `status` saying why; nothing here raises on data.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache
from typing import NamedTuple

import cv2
import numpy as np

from domain.occupancy_map import OccupancyGrid
from domain.se2 import transform_points
from perception.config import DetectionConfig

WallDistance = Callable[[np.ndarray, np.ndarray], np.ndarray]

# R0 of lcmtypes/depth_image_lcmt.lcm: camera z -> body x, camera x -> -body y, y -> -body z.
R0 = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])

STATUS_OK = "ok"
STATUS_EMPTY = "no valid depth"
STATUS_SIZE = "frame size does not match the intrinsics"
STATUS_NONFINITE = "non-finite depth values"
STATUS_DECODE = "undecodable image"
STATUS_TYPE = "not a 2-D depth array"

# Image edges that cut a detection (bits of `Detection.cut`); the image's left is column 0.
# CUT_OCCLUDED: a nearer surface beside the body in the image hides its other side.
CUT_TOP, CUT_BOTTOM, CUT_LEFT, CUT_RIGHT, CUT_OCCLUDED = 1, 2, 4, 8, 16
CUT_NAMES = (
    (CUT_TOP, "top"),
    (CUT_BOTTOM, "bottom"),
    (CUT_LEFT, "left"),
    (CUT_RIGHT, "right"),
    (CUT_OCCLUDED, "occluded"),
)


def cut_edges(cut: int) -> list[str]:
    """Names of the image edges in a CUT_* bit mask."""
    return [name for bit, name in CUT_NAMES if cut & bit]


@dataclass(frozen=True)
class CameraIntrinsics:
    width: int  # [px]
    height: int  # [px]
    fx: float  # [px]
    fy: float  # [px]
    cx: float  # [px]
    cy: float  # [px]
    depth_scale: float = 0.001  # [m per unit] (millimetres)

    def __post_init__(self) -> None:
        if self.width <= 0 or self.height <= 0 or self.fx <= 0 or self.fy <= 0:
            raise ValueError("camera size and focal lengths must be positive")
        if not self.depth_scale > 0:
            raise ValueError("depth_scale must be positive")


def rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


@dataclass(frozen=True)
class FloorFrame:
    """Camera -> floor frame: p_floor = rotation @ p_cam + translation; z up, floor at z = 0."""

    rotation: np.ndarray = field(compare=False)  # (3, 3) R_floor_cam
    translation: np.ndarray = field(compare=False)  # (3,) optical centre in the floor frame [m]

    @classmethod
    def from_gimbal(cls, pan: float, tilt: float, mount: tuple[float, float, float]) -> FloorFrame:
        """The body frame of `depth_image_lcmt`: R_body_cam = Rz(pan) Ry(tilt) R0."""
        return cls(rot_z(pan) @ rot_y(tilt) @ R0, np.asarray(mount, dtype=float))

    @classmethod
    def level(cls, camera_height: float) -> FloorFrame:
        """A camera with a horizontal optical axis at `camera_height` above the floor."""
        return cls(R0.copy(), np.array([0.0, 0.0, camera_height]))

    @classmethod
    def from_plane(cls, a: float, b: float, c: float, d: float) -> FloorFrame:
        """The floor plane a x + b y + c z + d = 0 in the camera frame; floor x is the camera's
        optical axis projected on the floor."""
        n = np.array([a, b, c], dtype=float)
        norm = float(np.linalg.norm(n))
        if not math.isfinite(norm) or norm < 1e-9 or not math.isfinite(d):
            raise ValueError("floor plane needs a finite, non-zero normal")
        n, d = n / norm, d / norm
        if d < 0:  # orient the normal so that the camera (p = 0) lies above the floor
            n, d = -n, -d
        if d < 1e-6:
            raise ValueError("the camera lies on the floor plane")
        up = n  # height = n . p + d
        fwd = np.array([0.0, 0.0, 1.0]) - n[2] * n
        if np.linalg.norm(fwd) < 1e-6:
            raise ValueError("the camera looks straight along the floor normal")
        fwd /= np.linalg.norm(fwd)
        left = np.cross(up, fwd)
        return cls(np.stack([fwd, left, up]), np.array([0.0, 0.0, d]))

    def to_camera(self, p_floor: np.ndarray) -> np.ndarray:
        return self.rotation.T @ (np.asarray(p_floor, dtype=float) - self.translation)


@dataclass(frozen=True)
class Detection:
    """One person, in the floor frame (the body frame for the robot's camera)."""

    x: float  # body axis on the floor, forward [m]
    y: float  # left [m]
    height: float  # top of the visible body above the floor [m]
    area: float  # visible surface [m^2]
    width: float  # footprint extent along its major axis [m]
    points: int  # back-projected points in the cluster (after subsampling) [-]
    camera_xyz: tuple[float, float, float]  # body axis at half height, camera frame [m]
    cut: int = 0  # CUT_* bits: image edges the visible body touches (it continues beyond)


@dataclass(frozen=True)
class DetectionResult:
    detections: list[Detection]
    status: str = STATUS_OK  # STATUS_OK, or why the frame was rejected
    candidates: int = 0  # clusters examined (for diagnostics)
    planar: int = 0  # person-sized clusters rejected as flat vertical surfaces

    @property
    def ok(self) -> bool:
        return self.status == STATUS_OK


def decode_depth_png(data: bytes) -> np.ndarray | None:
    """A 16-bit (or 8-bit) single-channel PNG as a 2-D array; None when undecodable."""
    if not data:
        return None
    buf = np.frombuffer(bytes(data), dtype=np.uint8)
    try:
        img = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)
    except cv2.error:
        return None
    if img is None or img.ndim != 2:
        return None
    return img


@lru_cache(maxsize=8)
def _rays(
    camera: CameraIntrinsics, stride: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Unit-depth rays (3, N) of the subsampled pixels, their pixel-area factor (N,) and row
    and column index (N,) in the subsampled grid."""
    v, u = np.mgrid[0 : camera.height : stride, 0 : camera.width : stride]
    rays = np.stack(
        [
            (u.ravel() - camera.cx) / camera.fx,
            (v.ravel() - camera.cy) / camera.fy,
            np.ones(u.size),
        ]
    ).astype(np.float32)
    area = np.float32(stride * stride / (camera.fx * camera.fy))
    rows = (v.ravel() // stride).astype(np.int32)
    cols = (u.ravel() // stride).astype(np.int32)
    return rays, np.full(u.size, area, dtype=np.float32), rows, cols


def _frame_array(depth: object, camera: CameraIntrinsics) -> tuple[np.ndarray | None, str]:
    if isinstance(depth, bytes | bytearray | memoryview):
        depth = decode_depth_png(bytes(depth))
        if depth is None:
            return None, STATUS_DECODE
    if not isinstance(depth, np.ndarray) or depth.ndim != 2:
        return None, STATUS_TYPE
    if depth.shape != (camera.height, camera.width):
        return None, STATUS_SIZE
    if depth.dtype.kind == "f" and not np.isfinite(depth).all():
        return None, STATUS_NONFINITE
    if depth.dtype.kind not in "fui":
        return None, STATUS_TYPE
    return depth, STATUS_OK


class _Cloud(NamedTuple):
    """Floor-frame points of a frame (or a cluster), one entry per subsampled pixel."""

    x: np.ndarray  # [m]
    y: np.ndarray  # [m]
    h: np.ndarray  # height above the floor [m]
    area: np.ndarray  # visible surface [m^2]
    row: np.ndarray  # row in the subsampled image [-]
    col: np.ndarray  # column in the subsampled image [-]
    depth: np.ndarray  # along the optical axis [m]

    def take(self, index: np.ndarray) -> _Cloud:
        return _Cloud(*(a[index] for a in self))


_PLANAR = object()  # _judge's verdict on a person-sized flat vertical surface
MIN_CELL_POINTS = 3  # a surface cell with fewer points gives no usable mean [-]


def _surface_cells(
    pts: _Cloud, along: np.ndarray, cell: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The surface averaged in cells `cell` wide along the footprint's major axis and 2 `cell`
    high: per cell the mean point and its `along` (K, 4), surface (K,), point count (K,), and
    column and row index (K,). Cells with fewer than MIN_CELL_POINTS points are left out."""
    si = np.floor((along - along.min()) / cell).astype(np.int64)
    hi = np.floor((pts.h - pts.h.min()) / (2.0 * cell)).astype(np.int64)
    key = si * (int(hi.max()) + 1) + hi
    keys, inverse, count = np.unique(key, return_inverse=True, return_counts=True)
    weight = np.bincount(inverse, weights=pts.area)
    means = np.stack(
        [np.bincount(inverse, weights=pts.area * v) / weight for v in (pts.x, pts.y, pts.h, along)],
        axis=1,
    )
    ok = count >= MIN_CELL_POINTS
    height = int(hi.max()) + 1
    return means[ok], weight[ok], count[ok], keys[ok] // height, keys[ok] % height


def _plane_fit(points: np.ndarray, weight: np.ndarray) -> tuple[float, np.ndarray]:
    """Weighted least-squares plane through `points` (K, 3): the RMS distance of the points
    from it [m] and its unit normal."""
    w = weight / weight.sum()
    centred = points - w @ points
    values, vectors = np.linalg.eigh((centred * w[:, None]).T @ centred)
    return math.sqrt(max(float(values[0]), 0.0)), vectors[:, 0]


def _occluded(pts: _Cloud, image: np.ndarray, margin: float) -> tuple[bool, bool]:
    """(left, right): on a third of its rows or more, the pixels just beside the cluster's
    left (right) end in the image hold a surface nearer by `margin` (an occluder hiding part
    of the body on that side)."""
    order = np.lexsort((pts.col, pts.row))
    row, col, depth = pts.row[order], pts.col[order], pts.depth[order]
    _, first, count = np.unique(row, return_index=True, return_counts=True)
    last = first + count - 1
    width = image.shape[1]
    sides = []
    for ends, step in ((first, -1), (last, 1)):
        r, d = row[ends], depth[ends]
        nearer = np.zeros(len(ends), dtype=bool)
        for offset in (step, 2 * step):
            c = col[ends] + offset
            inside = (c >= 0) & (c < width)
            beside = np.zeros(len(ends), dtype=np.float32)
            beside[inside] = image[r[inside], c[inside]]
            nearer |= (beside > 0) & (beside < d - margin)
        sides.append(3 * int(nearer.sum()) >= len(ends))
    return sides[0], sides[1]


def mapped_wall_distance(grid: OccupancyGrid, robot: tuple[float, float, float]) -> WallDistance:
    """Distance [m] from body-frame points (x forward, y left) of a robot at `robot` (x, y,
    theta in the map) to the map's nearest obstacle: what `PersonDetector.detect` needs to
    tell a person from the mapped walls."""

    def distance(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        world = transform_points(robot, np.stack([x, y], axis=1))
        return grid.distance_at(world[:, 0], world[:, 1])

    return distance


class _Scene(NamedTuple):
    """What judging a cluster needs besides its points."""

    image: np.ndarray  # the subsampled depth [m] (0 where out of range)
    camera_xy: tuple[float, float]  # optical centre in the floor frame [m]
    beside: _Cloud  # points near mapped walls, which only add to a person's position
    wall_distance: WallDistance | None


class PersonDetector:
    """Detects people in depth frames; stateless apart from cached ray tables."""

    def __init__(self, config: DetectionConfig | None = None) -> None:
        self.config = config or DetectionConfig()

    def detect(
        self,
        depth: np.ndarray | bytes,
        camera: CameraIntrinsics,
        floor: FloorFrame,
        wall_distance: WallDistance | None = None,
    ) -> DetectionResult:
        """People in one frame. `depth` is a raw array (units of camera.depth_scale, 0 = no
        return) or PNG bytes; `wall_distance(x, y)`: distance [m] from floor-frame points to
        the mapped walls (`mapped_wall_distance`), to leave those walls out."""
        cfg = self.config
        frame, status = _frame_array(depth, camera)
        if frame is None:
            return DetectionResult([], status)
        stride = max(1, math.ceil(camera.width / cfg.max_columns))
        rays, pix_area, rows, cols = _rays(camera, stride)
        z = frame[::stride, ::stride].ravel().astype(np.float32) * np.float32(camera.depth_scale)
        valid = (z > cfg.min_range) & (z < cfg.max_range)
        if not valid.any():
            return DetectionResult([], STATUS_EMPTY)
        z = z[valid]
        rot = floor.rotation.astype(np.float32)
        t = floor.translation.astype(np.float32)
        dirs = rot @ rays[:, valid]
        h = dirs[2] * z + t[2]
        band = (h > cfg.floor_margin) & (h < cfg.ceiling_height)
        zb = z[band]
        cloud = _Cloud(
            dirs[0, band] * zb + t[0],
            dirs[1, band] * zb + t[1],
            h[band],
            pix_area[valid][band] * zb * zb,
            rows[valid][band],
            cols[valid][band],
            zb,
        )
        beside = cloud.take(np.zeros(cloud.x.size, dtype=bool))
        if wall_distance is not None and cloud.x.size:
            d = np.asarray(wall_distance(cloud.x, cloud.y), dtype=float)
            beside = cloud.take((d > cfg.wall_surface) & (d <= cfg.map_clearance))
            cloud = cloud.take(d > cfg.map_clearance)
        if cloud.x.size == 0:
            return DetectionResult([])
        image = np.zeros(valid.shape, dtype=np.float32)
        image[valid] = z
        image = image.reshape(int(rows[-1]) + 1, int(cols[-1]) + 1)
        scene = _Scene(image, (float(t[0]), float(t[1])), beside, wall_distance)
        people, candidates, planar = self._cluster(cloud, scene)
        out = []
        for x, y, top, a, width, n, cut in people:
            cam = floor.to_camera(np.array([x, y, 0.5 * top]))
            xyz = (float(cam[0]), float(cam[1]), float(cam[2]))
            out.append(Detection(float(x), float(y), float(top), float(a), width, n, xyz, cut))
        return DetectionResult(out, STATUS_OK, candidates, planar)

    def _cluster(self, cloud: _Cloud, scene: _Scene) -> tuple[list[tuple], int, int]:
        """People among the clusters of `cloud`."""
        cfg = self.config
        cell = cfg.cell_size
        px, py = cloud.x, cloud.y
        x0, y0 = float(px.min()), float(py.min())
        ci = ((px - x0) / cell).astype(np.int32)
        cj = ((py - y0) / cell).astype(np.int32)
        shape = (int(ci.max()) + 1, int(cj.max()) + 1)
        lin = ci * shape[1] + cj
        surface = np.bincount(lin, weights=cloud.area, minlength=shape[0] * shape[1])
        surface = surface.reshape(shape).astype(np.float32)
        occupied = (surface > cfg.min_cell_area).astype(np.uint8)
        n_labels, labels, stats, _ = cv2.connectedComponentsWithStats(occupied, connectivity=8)
        smooth = cv2.GaussianBlur(surface, (0, 0), cfg.smoothing / cell)
        k = 2 * round(0.5 * cfg.peak_separation / cell) + 1
        kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))
        is_peak = (smooth >= cv2.dilate(smooth, kernel)) & (occupied > 0)
        pi, pj = np.nonzero(is_peak)
        point_label = labels.ravel()[lin]
        comp_surface = np.bincount(labels.ravel(), weights=surface.ravel(), minlength=n_labels)
        people: list[tuple] = []
        candidates = planar = 0
        max_cells = cfg.max_group_extent / cell
        min_surface = min(cfg.min_area, cfg.min_cut_area)
        for c in range(1, n_labels):
            if max(stats[c, cv2.CC_STAT_WIDTH], stats[c, cv2.CC_STAT_HEIGHT]) > max_cells:
                continue  # a wall (or a crowd merged with one): no person shape to judge
            if comp_surface[c] < min_surface:
                continue
            peaks = self._suppress(pi, pj, labels[pi, pj] == c, smooth)
            idx = np.flatnonzero(point_label == c)
            groups = [idx]
            if len(peaks) > 1:
                d2 = (ci[idx, None] - peaks[None, :, 0]) ** 2
                d2 += (cj[idx, None] - peaks[None, :, 1]) ** 2
                owner = self._objects(peaks, smooth)[np.argmin(d2, axis=1)]
                groups = [idx[owner == o] for o in np.unique(owner)]
            for g in groups:
                candidates += 1
                person = self._judge(cloud.take(g), scene)
                if person is _PLANAR:
                    planar += 1
                elif person is not None:
                    people.append(person)
        return people, candidates, planar

    def _suppress(
        self, pi: np.ndarray, pj: np.ndarray, mine: np.ndarray, smooth: np.ndarray
    ) -> np.ndarray:
        """Peaks of one component, strongest first, none closer than peak_separation."""
        cand = np.stack([pi[mine], pj[mine]], axis=1)
        if len(cand) <= 1:
            return cand
        cand = cand[np.argsort(-smooth[cand[:, 0], cand[:, 1]], kind="stable")]
        min_d2 = (self.config.peak_separation / self.config.cell_size) ** 2
        kept: list[np.ndarray] = []
        for p in cand:
            if all(float(((p - q) ** 2).sum()) >= min_d2 for q in kept):
                kept.append(p)
        return np.array(kept)

    def _objects(self, peaks: np.ndarray, smooth: np.ndarray) -> np.ndarray:
        """Object id per peak: peaks joined by a ridge (no valley deeper than `valley_ratio`
        of the lower peak between them) are one object, e.g. a wall; people standing side by
        side leave a valley between their bodies."""
        n = len(peaks)
        parent = np.arange(n)

        def root(i: int) -> int:
            while parent[i] != i:
                i = parent[i]
            return i

        height = smooth[peaks[:, 0], peaks[:, 1]]
        for a in range(n):
            for b in range(a + 1, n):
                steps = int(np.abs(peaks[a] - peaks[b]).max()) + 1
                t = np.linspace(0.0, 1.0, steps + 1)
                line = np.rint(peaks[a] + t[:, None] * (peaks[b] - peaks[a])).astype(int)
                floor = float(smooth[line[:, 0], line[:, 1]].min())
                if floor >= self.config.valley_ratio * min(height[a], height[b]):
                    parent[root(b)] = root(a)
        return np.array([root(i) for i in range(n)])

    def _judge(self, pts: _Cloud, scene: _Scene) -> tuple | object | None:
        """(x, y, top, area, width, points, cut) if the cluster looks like a standing person,
        _PLANAR if it is person-sized but a flat vertical surface, else None. The position
        also counts the points beside it near a mapped wall, within `beside_reach`."""
        cfg, image, beside = self.config, scene.image, scene.beside
        occluded = _occluded(pts, image, cfg.occluder_margin)
        total = float(pts.area.sum())
        last_row, last_col = image.shape[0] - 1, image.shape[1] - 1
        cut = (
            (CUT_TOP if (pts.row == 0).any() else 0)
            | (CUT_BOTTOM if (pts.row == last_row).any() else 0)
            | (CUT_LEFT if (pts.col == 0).any() else 0)
            | (CUT_RIGHT if (pts.col == last_col).any() else 0)
            | (CUT_OCCLUDED if any(occluded) else 0)
        )
        top, bottom = float(pts.h.max()), float(pts.h.min())
        tall_enough = top >= cfg.min_top or (cut & CUT_TOP and top >= cfg.min_cut_top)
        if top > cfg.max_top or not tall_enough:
            return None
        if bottom > cfg.max_bottom and not cut & CUT_BOTTOM:
            return None
        if total < (cfg.min_cut_area if cut else cfg.min_area):
            return None
        w = pts.area / total
        mx, my = float(w @ pts.x), float(w @ pts.y)
        dx, dy = pts.x - mx, pts.y - my
        cxx, cyy, cxy = float(w @ (dx * dx)), float(w @ (dy * dy)), float(w @ (dx * dy))
        angle = 0.5 * math.atan2(2.0 * cxy, cxx - cyy)
        along = dx * math.cos(angle) + dy * math.sin(angle)
        width = float(along.max() - along.min())
        if width > cfg.max_width:
            return None
        # Uncut, the whole body shows; cut, at least a leg's width over the height that shows:
        # seen face on (surface / height) or obliquely, as beside an occluder (the footprint,
        # less what the depth noise, +-2 std, spreads it by).
        # Farther than where that noise reaches a leg's width, a part of a body is not told
        # from clutter.
        if cut:
            depth = float(w @ pts.depth)
            spread = 4.0 * cfg.depth_noise * depth * depth
            if spread > cfg.min_cut_width or np.unique(pts.col).size < cfg.min_cut_columns:
                return None
            if max(total / max(top - bottom, 1e-3), width - spread) < cfg.min_cut_width:
                return None
        if self._flat(pts, along):
            return _PLANAR
        xs, ys = pts.x, pts.y
        if beside.x.size:
            near = np.hypot(beside.x - mx, beside.y - my) <= cfg.beside_reach
            near &= (beside.h >= bottom) & (beside.h <= top)
            if near.any():
                a = np.concatenate([pts.area, beside.area[near]])
                xs, ys = np.concatenate([xs, beside.x[near]]), np.concatenate([ys, beside.y[near]])
                mx, my = float(a @ xs / a.sum()), float(a @ ys / a.sum())
        hidden = (occluded[0] or bool(cut & CUT_LEFT), occluded[1] or bool(cut & CUT_RIGHT))
        mx, my = self._silhouette_centre(xs, ys, (mx, my), hidden, scene)
        camera_xy = scene.camera_xy
        rx, ry = mx - camera_xy[0], my - camera_xy[1]
        rn = math.hypot(rx, ry)
        if rn > 1e-6:
            mx, my = mx + cfg.depth_bias * rx / rn, my + cfg.depth_bias * ry / rn
        return mx, my, top, total, width, int(pts.x.size), cut

    def _silhouette_centre(
        self,
        xs: np.ndarray,
        ys: np.ndarray,
        centroid: tuple[float, float],
        hidden: tuple[bool, bool],
        scene: _Scene,
    ) -> tuple[float, float]:
        """The centroid, moved sideways (across the line of sight) when one side of the body
        is hidden: by an occluder (a jamb between camera and person), or where points within
        `wall_surface` of a mapped wall were dropped. The other side's silhouette edge is a
        true edge of the body, so the axis lies `body_half_width` inside it; the visible part's
        centroid lies on the seen side, up to 0.1 m off beside a jamb (measured). Moved only
        toward the hidden side. An image edge cutting the body hides its side too."""
        cfg = self.config
        cx, cy = scene.camera_xy
        rx, ry = centroid[0] - cx, centroid[1] - cy
        rn = math.hypot(rx, ry)
        if rn < 1e-6 or xs.size < 2:
            return centroid
        lx, ly = -ry / rn, rx / rn  # across the line of sight, to its left
        side = (xs - cx) * lx + (ys - cy) * ly
        lo, hi = np.percentile(side, [2.0, 98.0])
        mid = (centroid[0] - cx) * lx + (centroid[1] - cy) * ly
        if hi - lo >= 2.0 * cfg.body_half_width:
            return centroid  # the whole width shows
        # The image's left is the line of sight's left (no camera roll).
        hidden_left, hidden_right = hidden
        if scene.wall_distance is not None:
            along = rn  # the edges, at the centroid's range
            edge = np.array([[along, hi + cfg.wall_surface], [along, lo - cfg.wall_surface]])
            ex = cx + edge[:, 0] * rx / rn + edge[:, 1] * lx
            ey = cy + edge[:, 0] * ry / rn + edge[:, 1] * ly
            near = np.asarray(scene.wall_distance(ex, ey), dtype=float) <= cfg.wall_surface
            hidden_left |= bool(near[0])
            hidden_right |= bool(near[1])
        if hidden_left == hidden_right:
            return centroid  # neither side, or both: no true edge to trust
        target = lo + cfg.body_half_width if hidden_left else hi - cfg.body_half_width
        shift = max(target - mid, 0.0) if hidden_left else min(target - mid, 0.0)
        return centroid[0] + shift * lx, centroid[1] + shift * ly

    def _flatness(self, width: float) -> float:
        """RMS [m] below which a surface `width` wide is flat: half what a body's flattest part
        (radius `body_radius`) leaves about a plane, 0.0373 w^2 / R for a circular arc, and at
        most `plane_tolerance`."""
        cfg = self.config
        return min(cfg.plane_tolerance, 0.5 * 0.0373 * width * width / cfg.body_radius)

    def _flat(self, pts: _Cloud, along: np.ndarray) -> bool:
        """True if one vertical plane at least `min_plane_width` wide, or two meeting at a
        corner, one at least `min_corner_face` wide, explain the surface: within `_flatness`,
        plus (in quadrature) the depth noise left in them, of its cell means."""
        cfg = self.config
        means, weight, count, s, hi = _surface_cells(pts, along, cfg.plane_cell)
        if len(means) < 4:
            return False
        # The noise left in a cell mean: depth_noise z^2 per point, averaged over the cell.
        depth = float(np.average(pts.depth, weights=pts.area))
        noise = 2.0 * cfg.depth_noise * depth * depth / math.sqrt(float(np.mean(count)))

        def width(sel: np.ndarray) -> float:
            """Extent of the cell means along the footprint (the surface's, less a cell)."""
            return float(np.ptp(means[sel, 3])) if sel.any() else 0.0

        def plane(sel: np.ndarray, min_width: float, flat_as: float) -> np.ndarray | None:
            """The normal of a vertical face on the cells `sel` at least `min_width` wide and
            as flat as cell means spread `flat_as` wide must be, else None."""
            too_narrow = width(sel) + cfg.plane_cell < min_width
            if too_narrow or np.ptp(hi[sel]) < 1:  # (one row of cells: no plane)
                return None
            rms, normal = _plane_fit(means[sel, :3], weight[sel])
            vertical = abs(float(normal[2])) <= math.sin(cfg.max_plane_tilt)
            # Noise adds to a flat surface's RMS in quadrature; 2 std of it are allowed.
            flat = rms <= math.hypot(self._flatness(flat_as), noise)
            return normal if vertical and flat else None

        everything = np.ones(len(s), dtype=bool)
        if plane(everything, cfg.min_plane_width, width(everything)) is not None:
            return True
        # Two faces meeting at a corner (a cabinet seen obliquely), split at each column
        # boundary: one face wider than half a body (each half of a body's visible arc is
        # nearly flat too), the other at least two cells and as flat, at min_corner_angle.
        wide, narrow = cfg.min_corner_face, 2 * cfg.plane_cell
        max_cos = math.cos(cfg.min_corner_angle)
        for k in np.unique(s)[1:]:
            for a, b in ((s < k, s >= k), (s >= k, s < k)):
                na = plane(a, wide, width(a))
                nb = plane(b, narrow, width(a)) if na is not None else None
                if nb is not None and abs(float(na @ nb)) <= max_cos:
                    return True
        return False


def fit_floor(
    depth: np.ndarray,
    camera: CameraIntrinsics,
    *,
    iterations: int = 1000,
    inlier_distance: float = 0.03,
    max_tilt: float = math.radians(60.0),
    seed: int = 0,
) -> FloorFrame | None:
    """RANSAC fit of the floor plane (the largest plane below the camera whose normal lies
    within `max_tilt` of the camera's up axis, -y), for frames given without floor geometry.
    None if there is none."""
    frame, _ = _frame_array(depth, camera)
    if frame is None:
        return None
    stride = max(1, math.ceil(camera.width / 160))
    rays, _, _, _ = _rays(camera, stride)
    z = frame[::stride, ::stride].ravel().astype(np.float64) * camera.depth_scale
    valid = z > 0
    if valid.sum() < 50:
        return None
    pts = (rays[:, valid] * z[valid]).T.astype(np.float64)
    rng = np.random.default_rng(seed)
    best, best_count = None, 0
    cos_tilt = math.cos(max_tilt)
    for _ in range(iterations):
        a, b, c = pts[rng.choice(len(pts), 3, replace=False)]
        n = np.cross(b - a, c - a)
        norm = np.linalg.norm(n)
        if norm < 1e-9:
            continue
        n /= norm
        if n @ a > 0:  # orient the normal from the plane toward the camera (up)
            n = -n
        if -n[1] < cos_tilt:  # "up" is the camera's -y: a floor, not a ceiling or a wall
            continue
        count = int((np.abs((pts - a) @ n) < inlier_distance).sum())
        if count > best_count:
            best, best_count = (n, float(-n @ a)), count
    if best is None:
        return None
    n, d = best
    inliers = pts[np.abs(pts @ n + d) < inlier_distance]
    centroid = inliers.mean(axis=0)
    _, _, vt = np.linalg.svd(inliers - centroid, full_matrices=False)
    n = vt[-1]
    try:
        return FloorFrame.from_plane(n[0], n[1], n[2], float(-n @ centroid))
    except ValueError:
        return None

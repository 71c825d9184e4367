"""Scan-to-map matching of a planar lidar scan against an occupancy grid (architecture §1,
issue 4): a signed-distance likelihood field, robust Gauss-Newton refinement on it, and a
vectorised correlative search for initialisation and recovery.

Why this combination (measured with `python -m bench.localization`: 360 beams, paper_doorway
room + corridor, 160 scans, 2 shared cores at load ~3.5):
- Gauss-Newton on the bilinearly interpolated signed distance field, started from the
  odometry prediction: 0.6 ms per scan (p50; p95 0.9 ms), mean error 0.26 cm / 0.10 deg,
  max 0.55 cm / 0.19 deg, with or without the guided person in the scan (sim.world's own
  lidar and odometry: 0.26 cm mean, 0.82 cm max). Bilinear interpolation of a
  distance field is exact along axis-aligned walls and its gradient is the wall normal, so
  this is point-to-line ICP without a nearest-neighbour search. But from a guess 0.5 m /
  20 deg off it converges (to 3 cm / 1 deg) in only 20 % of trials: wrong wall associations.
- Correlative search (Olson 2009) scores a whole window of translations x rotations with
  integer look-ups into a Gaussian-blurred field. Used alone for tracking (0.05 m / 1 deg
  steps) it costs 0.7 ms and is limited by its step: 1.6 cm mean, 3.4 cm max error. As the
  initialiser (+-0.8 m / +-34 deg, 0.1 m / 2 deg steps) followed by Gauss-Newton on its best
  candidates it succeeds in 100 % of the 0.5 m / 20 deg trials, in 10 ms (p50; p95 40 ms).
So tracking uses Gauss-Newton alone, and initialisation/recovery use the correlative search
followed by Gauss-Newton.

Robustness: residuals go through a Cauchy kernel (scale `kernel_scale`) and are truncated at
`clip` (a return farther than that from every mapped wall, e.g. on the guided person, gets
weight 0), so unmapped objects do not pull the pose.

The field is signed (negative inside obstacles) so a point pushed slightly into a wall still
has a gradient pointing out of it; the zero crossing lies on the occupied cells' boundary, where
`OccupancyGrid.ray_cast` puts its hits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from domain.se2 import wrap_angle

Pose = tuple[float, float, float]


@dataclass(frozen=True)
class MatchResult:
    pose: Pose  # [m, m, rad]
    information: np.ndarray  # 3x3 information matrix of the scan term (no prior) [1/m^2 ...]
    inlier_fraction: float  # returns within `inlier_distance` of a wall, of all returns [0, 1]
    mean_abs_residual: float  # over inliers [m]
    iterations: int


class LikelihoodField:
    """Signed distance [m] to the nearest occupied cell boundary on a grid (or, `signed`
    False, the distance to the nearest occupied cell centre, for maps made of scan hits),
    with bilinear look-ups (value and gradient) and a Gaussian score grid for correlative
    search."""

    def __init__(
        self,
        occupied: np.ndarray,
        resolution: float,
        origin: tuple[float, float],
        *,
        clip: float = 0.5,
        search_sigma: float = 0.1,
        signed: bool = True,
    ) -> None:
        occupied = np.asarray(occupied, dtype=bool)
        self.resolution = float(resolution)
        self.origin = (float(origin[0]), float(origin[1]))
        self.clip = float(clip)
        res = self.resolution
        if occupied.any() and not signed:
            # A point map (walls as scattered hits, several cells thick): distance to the
            # nearest hit's centre, 0 inside the band, so returns are not pushed to its edge.
            d = ndimage.distance_transform_edt(~occupied) * res
        elif occupied.any():
            outside = ndimage.distance_transform_edt(~occupied) * res - 0.5 * res
            inside = -(ndimage.distance_transform_edt(occupied) * res - 0.5 * res)
            d = np.where(occupied, inside, outside)
        else:
            d = np.full(occupied.shape, clip)
        d = np.clip(d, -clip, clip).astype(np.float64)
        # One border cell of "far from everything" so look-ups never index out of range.
        self.field = np.pad(d, 1, constant_values=clip)
        self.height, self.width = self.field.shape
        self.has_walls = bool(occupied.any())
        # Correlative search score: a Gaussian of the distance, clipped points score 0.
        score = np.exp(-0.5 * (d / search_sigma) ** 2)
        score[np.abs(d) >= clip] = 0.0
        self.score = np.pad(score, 1, constant_values=0.0).ravel()

    # --- look-ups ------------------------------------------------------------------------
    def lookup(self, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(distance, d/dx, d/dy) at world points (N, 2), bilinear; points off the grid get
        `clip` and zero gradient."""
        res = self.resolution
        # Continuous index in the padded array measured from cell centres.
        u = (pts[:, 0] - self.origin[0]) / res + 0.5
        v = (pts[:, 1] - self.origin[1]) / res + 0.5
        j0 = np.floor(u).astype(np.int64)
        i0 = np.floor(v).astype(np.int64)
        ok = (j0 >= 0) & (j0 < self.width - 1) & (i0 >= 0) & (i0 < self.height - 1)
        j0 = np.where(ok, j0, 0)
        i0 = np.where(ok, i0, 0)
        fu = u - j0
        fv = v - i0
        f = self.field
        d00 = f[i0, j0]
        d01 = f[i0, j0 + 1]
        d10 = f[i0 + 1, j0]
        d11 = f[i0 + 1, j0 + 1]
        a = d00 + fu * (d01 - d00)
        b = d10 + fu * (d11 - d10)
        dist = a + fv * (b - a)
        gx = ((1 - fv) * (d01 - d00) + fv * (d11 - d10)) / res
        gy = (b - a) / res
        dist = np.where(ok, dist, self.clip)
        gx = np.where(ok, gx, 0.0)
        gy = np.where(ok, gy, 0.0)
        return dist, gx, gy

    # --- refinement ----------------------------------------------------------------------
    def refine(
        self,
        pts_body: np.ndarray,
        guess: Pose,
        *,
        prior: Pose | None = None,
        prior_information: np.ndarray | None = None,
        sigma: float = 0.03,
        kernel_scale: float = 0.05,
        inlier_distance: float = 0.08,
        information_scale: float = 1.0,
        iterations: int = 10,
    ) -> MatchResult:
        """Robust Gauss-Newton: minimise sum rho(d(T p_i) / sigma) (+ the prior's quadratic
        term), d the field, rho the Cauchy kernel, returns beyond `clip` ignored.

        `information_scale` (< 1) discounts the scan's information because neighbouring beams'
        errors are correlated (map quantisation, wall texture), so the covariance is honest."""
        x, y, th = guess
        n = len(pts_body)
        inv_s2 = 1.0 / (sigma * sigma)
        c2 = kernel_scale * kernel_scale
        h_scan = np.zeros((3, 3))
        it = 0
        while it < iterations:
            it += 1
            c, s = math.cos(th), math.sin(th)
            px = c * pts_body[:, 0] - s * pts_body[:, 1]
            py = s * pts_body[:, 0] + c * pts_body[:, 1]
            world = np.column_stack((px + x, py + y))
            d, gx, gy = self.lookup(world)
            w = np.where(np.abs(d) < self.clip * 0.999, 1.0 / (1.0 + d * d / c2), 0.0)
            jt = -py * gx + px * gy  # d(distance)/d(theta)
            jac = np.column_stack((gx, gy, jt))
            wj = jac * (w * inv_s2)[:, None]
            h_scan = (wj.T @ jac) * information_scale
            g = (wj.T @ d) * information_scale
            h = h_scan.copy()
            if prior is not None and prior_information is not None:
                e = np.array([x - prior[0], y - prior[1], wrap_angle(th - prior[2])])
                h += prior_information
                g += prior_information @ e
            h += np.eye(3) * 1e-9  # keeps an empty scan's system solvable
            step = -np.linalg.solve(h, g)
            x, y, th = x + step[0], y + step[1], wrap_angle(th + step[2])
            if abs(step[0]) + abs(step[1]) < 1e-4 and abs(step[2]) < 1e-4:
                break
        c, s = math.cos(th), math.sin(th)
        world = np.column_stack(
            (
                c * pts_body[:, 0] - s * pts_body[:, 1] + x,
                s * pts_body[:, 0] + c * pts_body[:, 1] + y,
            )
        )
        d, _, _ = self.lookup(world)
        inl = np.abs(d) < inlier_distance
        n_in = int(inl.sum())
        return MatchResult(
            pose=(float(x), float(y), float(th)),
            information=h_scan,
            inlier_fraction=n_in / n if n else 0.0,
            mean_abs_residual=float(np.abs(d[inl]).mean()) if n_in else math.inf,
            iterations=it,
        )

    # --- correlative search ----------------------------------------------------------------
    def search(
        self,
        pts_body: np.ndarray,
        center: Pose,
        *,
        xy_window: float,
        theta_window: float,
        xy_step: float,
        theta_step: float,
        candidates: int,
        max_points: int = 120,
    ) -> list[tuple[Pose, float]]:
        """Exhaustive search of translations (multiples of whole cells) and rotations around
        `center`; returns up to `candidates` (pose, mean score) pairs, best first, at most one
        per rotation so they are distinct hypotheses."""
        if len(pts_body) == 0:
            return []
        if len(pts_body) > max_points:
            pts_body = pts_body[np.linspace(0, len(pts_body) - 1, max_points).astype(int)]
        res = self.resolution
        step_cells = max(1, round(xy_step / res))
        k = int(xy_window / (step_cells * res))
        offs = np.arange(-k, k + 1) * step_cells
        di, dj = np.meshgrid(offs, offs, indexing="ij")
        di, dj = di.ravel(), dj.ravel()
        n_th = int(theta_window / theta_step)
        thetas = center[2] + np.arange(-n_th, n_th + 1) * theta_step
        c, s = np.cos(thetas)[:, None], np.sin(thetas)[:, None]
        px = c * pts_body[None, :, 0] - s * pts_body[None, :, 1] + center[0]
        py = s * pts_body[None, :, 0] + c * pts_body[None, :, 1] + center[1]
        col = np.floor((px - self.origin[0]) / res).astype(np.int64) + 1  # +1: padding
        row = np.floor((py - self.origin[1]) / res).astype(np.int64) + 1
        # Shifted indices that leave the grid score nothing: clamp them to a zero border cell.
        scores = np.empty((len(thetas), len(di)))
        for a in range(len(thetas)):
            r = row[a][None, :] + di[:, None]
            q = col[a][None, :] + dj[:, None]
            ok = (r >= 0) & (r < self.height) & (q >= 0) & (q < self.width)
            flat = np.where(ok, r * self.width + q, 0)  # index 0 is a border cell (score 0)
            scores[a] = self.score[flat].sum(axis=1)
        best_t = scores.argmax(axis=1)
        best_s = scores[np.arange(len(thetas)), best_t]
        order = np.argsort(-best_s)
        out: list[tuple[Pose, float]] = []
        for a in order:
            # Keep only local maxima over rotation so neighbours of one peak do not crowd out
            # the second hypothesis.
            lo, hi = max(a - 1, 0), min(a + 2, len(thetas))
            if best_s[a] < best_s[lo:hi].max():
                continue
            t = best_t[a]
            pose = (
                center[0] + dj[t] * res,
                center[1] + di[t] * res,
                float(wrap_angle(thetas[a])),
            )
            out.append((pose, float(best_s[a] / len(pts_body))))
            if len(out) >= candidates:
                break
        return out


def scan_to_points(
    ranges: np.ndarray,
    angle_min: float,
    angle_increment: float,
    range_min: float,
    range_max: float,
    offset: Pose = (0.0, 0.0, 0.0),
) -> np.ndarray:
    """Valid returns (finite, range_min <= r < range_max) as (N, 2) points in the body frame,
    the lidar mounted at `offset` (x, y, yaw) in the body frame."""
    r = np.asarray(ranges, dtype=np.float64)
    ang = angle_min + angle_increment * np.arange(r.size) + offset[2]
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(r) & (r >= range_min) & (r < range_max)
    r, ang = r[ok], ang[ok]
    # The mount's yaw is already in `ang`; its translation shifts every point.
    return np.column_stack((r * np.cos(ang) + offset[0], r * np.sin(ang) + offset[1]))

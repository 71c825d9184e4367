"""The depth camera on its pan/tilt gimbal (architecture §5): a RealSense-D435-like pinhole
camera rendering the floor, the map's walls extruded to `wall_height`, unmapped furniture as
vertical rectangular `Panel`s (a door leaf, a partition; `box_panels` makes a cabinet) and the
person as an upright cylinder into 16-bit millimetre depth with depth-dependent noise.

Frames follow `lcmtypes/depth_image_lcmt.lcm`: camera x right, y down, z forward;
R_body_cam = Rz(pan) Ry(tilt) R0. Pixel (u, v) has its centre at image coordinates (u, v)
(OpenCV's convention), so cx = (width - 1) / 2.

Speed: walls come from `domain.ray_casting.WallCaster`; the gimbal never rolls, so a pixel's
horizontal direction depends only on q = tan(azimuth relative to the pan direction)
= -a / (cos(tilt) - sin(tilt) b) with (a, b) = ((u - cx) / fx, (v - cy) / fy). Walls are
found by one 2-D ray cast per sample of q (`azimuth_oversample` per column) and looked up per
pixel; floor and person are analytic.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from domain.occupancy_map import OccupancyGrid
from domain.ray_casting import WallCaster
from sim.config import CameraConfig, GimbalConfig


class Gimbal:
    """Rate-limited pan/tilt servo tracking the latest command (held when none arrives)."""

    def __init__(self, cfg: GimbalConfig) -> None:
        self.cfg = cfg
        self.pan, self.tilt = cfg.home_pan, cfg.home_tilt
        self.target = (self.pan, self.tilt)

    def command(self, pan: float, tilt: float) -> None:
        c = self.cfg
        self.target = (min(max(pan, c.pan_min), c.pan_max), min(max(tilt, c.tilt_min), c.tilt_max))

    def step(self, dt: float) -> None:
        c = self.cfg
        dp = self.target[0] - self.pan
        dtl = self.target[1] - self.tilt
        self.pan += max(-c.max_pan_rate * dt, min(c.max_pan_rate * dt, dp))
        self.tilt += max(-c.max_tilt_rate * dt, min(c.max_tilt_rate * dt, dtl))


@dataclass(frozen=True)
class Panel:
    """A vertical rectangle from (x0, y0) to (x1, y1) in the world, `bottom` to `top` high [m]."""

    x0: float
    y0: float
    x1: float
    y1: float
    bottom: float
    top: float


def box_panels(
    x: float, y: float, length: float, depth: float, yaw: float, height: float
) -> tuple[Panel, ...]:
    """The four sides of a box standing on the floor (a cabinet), centred at (x, y)."""
    c, s = math.cos(yaw), math.sin(yaw)
    half = [(-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5)]
    corners = [
        (x + c * u * length - s * v * depth, y + s * u * length + c * v * depth) for u, v in half
    ]
    return tuple(
        Panel(*corners[k], *corners[(k + 1) % 4], 0.0, height) for k in range(len(corners))
    )


@dataclass(frozen=True)
class CameraPose:
    """Optical centre in the world [m] and the ray frame's yaw (robot heading + pan) and tilt."""

    x: float
    y: float
    z: float
    yaw: float
    tilt: float


class DepthCamera:
    def __init__(
        self, cfg: CameraConfig, grid: OccupancyGrid, panels: tuple[Panel, ...] = ()
    ) -> None:
        self.cfg = cfg
        self.panels = panels
        self.caster = WallCaster(grid)
        self.fx = self.fy = cfg.fx
        self.cx, self.cy = (cfg.width - 1) / 2, (cfg.height - 1) / 2
        self.a = ((np.arange(cfg.width) - self.cx) / self.fx).astype(np.float32)[None, :]
        self.b = ((np.arange(cfg.height) - self.cy) / self.fy).astype(np.float32)[:, None]
        self.n_rays = max(2, round(cfg.azimuth_oversample * cfg.width))

    def pose(self, robot: tuple[float, float, float], pan: float, tilt: float) -> CameraPose:
        x, y, th = robot
        c, s = math.cos(th), math.sin(th)
        m = self.cfg
        return CameraPose(
            x + c * m.mount_x - s * m.mount_y,
            y + s * m.mount_x + c * m.mount_y,
            m.mount_z,
            th + pan,
            tilt,
        )

    def render(self, cam: CameraPose, person: tuple[float, float, float, float]) -> np.ndarray:
        """Noiseless depth [m] (float32, 0 = no return); person = (x, y, radius, height)."""
        cfg = self.cfg
        ct, st = math.cos(cam.tilt), math.sin(cam.tilt)
        a = self.a  # (1, W)
        hx = ct - st * self.b  # (H, 1) forward horizontal component of the ray
        dz = -st - ct * self.b  # (H, 1) vertical component (camera-z component is 1)
        inv_hx = 1.0 / hx
        q = -a * inv_hx  # (H, W) tan of the azimuth relative to the pan direction
        # Floor: t = -z / dz on rows looking down (per row), else no return.
        floor_row = np.where(dz < 0, -cam.z / np.where(dz < 0, dz, -1.0), np.inf)
        depth = np.broadcast_to(floor_row, q.shape).astype(np.float32)
        # Walls: 2-D rays at samples of q, looked up per pixel.
        q_min, q_max = float(q.min()), float(q.max())
        q_rays = np.linspace(q_min, q_max, self.n_rays)
        r_wall = self.caster.cast(cam.x, cam.y, cam.yaw + np.arctan(q_rays), cfg.depth_max * 1.5)
        r_wall = np.minimum(r_wall, 1e4).astype(np.float32)  # no hit: far away, finite math
        scale = (self.n_rays - 1) / max(q_max - q_min, 1e-9)
        idx = ((q - q_min) * scale + 0.5).astype(np.intp)
        inv_horiz = 1.0 / np.sqrt(hx * hx + a * a)  # (H, W) 1 / horizontal length per depth
        t_wall = r_wall[idx] * inv_horiz
        z_wall = cam.z + t_wall * dz
        nearer = t_wall < depth
        # A wall hides what lies behind it; a ray passing above its top finds nothing.
        depth[nearer & (z_wall <= cfg.wall_height)] = t_wall[nearer & (z_wall <= cfg.wall_height)]
        depth[nearer & (z_wall > cfg.wall_height)] = np.inf
        for panel in self.panels:
            self._render_panel(depth, cam, panel, a, hx, dz)
        self._render_person(depth, cam, person, a, hx, dz, inv_horiz)
        depth[~np.isfinite(depth)] = 0.0
        return depth

    def _render_panel(self, depth, cam, panel: Panel, a, hx, dz) -> None:
        """Ray-rectangle intersection per pixel: cam + t d = p0 + u (p1 - p0), 0 <= u <= 1."""
        cyw, syw = math.cos(cam.yaw), math.sin(cam.yaw)
        dxw = cyw * hx + syw * a  # (H, W) world ray direction per unit depth
        dyw = syw * hx - cyw * a
        ex, ey = panel.x1 - panel.x0, panel.y1 - panel.y0
        wx, wy = panel.x0 - cam.x, panel.y0 - cam.y
        den = dxw * ey - dyw * ex
        ok = np.abs(den) > 1e-9
        den = np.where(ok, den, 1.0)
        t = (wx * ey - wy * ex) / den
        u = (wx * dyw - wy * dxw) / den
        z = cam.z + t * dz
        hit = ok & (t > 0) & (u >= 0) & (u <= 1) & (z >= panel.bottom) & (z <= panel.top)
        hit &= t < depth
        depth[hit] = t[hit]

    def _render_person(self, depth, cam, person, a, hx, dz, inv_horiz) -> None:
        """Upright cylinder, drawn only in the image columns its azimuth range can reach."""
        px, py, pr, ph = person
        ox, oy = cam.x - px, cam.y - py
        dist = math.hypot(ox, oy)
        if dist <= pr:
            return
        rel = math.remainder(math.atan2(-oy, -ox) - cam.yaw, 2 * math.pi)
        half = math.asin(pr / dist)
        if abs(rel) - half >= math.pi / 2:
            return  # behind the camera
        lo = math.tan(max(rel - half, -1.55))
        hi = math.tan(min(rel + half, 1.55))
        # q = -a / hx with hx in [hx_min, hx_max] over the rows: columns whose q range meets
        # [lo, hi].
        col_q = -self.a[0]
        qa, qb = col_q / float(hx.max()), col_q / float(hx.min())
        cols = np.flatnonzero((np.maximum(qa, qb) >= lo) & (np.minimum(qa, qb) <= hi))
        if cols.size == 0:
            return
        sl = slice(int(cols[0]), int(cols[-1]) + 1)
        a_s = a[:, sl]
        cyw, syw = math.cos(cam.yaw), math.sin(cam.yaw)
        dxw = cyw * hx + syw * a_s  # world ray direction per unit depth
        dyw = syw * hx - cyw * a_s
        aa = hx * hx + a_s * a_s
        bb = ox * dxw + oy * dyw
        disc = bb * bb - aa * (ox * ox + oy * oy - pr * pr)
        hit = disc >= 0
        t_p = (-bb - np.sqrt(np.maximum(disc, 0))) / aa
        z_p = cam.z + t_p * dz
        sub = depth[:, sl]
        body = hit & (t_p > 0) & (z_p >= 0) & (z_p <= ph) & (t_p < sub)
        sub[body] = t_p[body]

    def sense(self, depth: np.ndarray, rng: np.random.Generator | None) -> np.ndarray:
        """Sensor model: noise ~ depth^2, random holes, range limits; uint16 millimetres."""
        cfg = self.cfg
        if rng is not None:
            noise = rng.standard_normal(depth.shape, dtype=np.float32)
            depth = depth + noise * (cfg.depth_noise * depth * depth)
            depth[rng.random(depth.shape, dtype=np.float32) < cfg.invalid_fraction] = 0.0
        depth = np.where((depth >= cfg.depth_min) & (depth <= cfg.depth_max), depth, 0.0)
        return np.rint(depth * 1000.0).astype(np.uint16)

    @staticmethod
    def encode_png(depth_mm: np.ndarray) -> bytes:
        ok, buf = cv2.imencode(".png", depth_mm, [cv2.IMWRITE_PNG_COMPRESSION, 0])
        if not ok:
            raise RuntimeError("PNG encoding failed")
        return buf.tobytes()

"""Occupancy-grid maps in the ROS `map_server` format (architecture §7): a PGM image and a YAML
file with `image`, `resolution`, `origin`, `negate`, `occupied_thresh`, `free_thresh`.

Row 0 of the arrays is the bottom of the map (y = origin_y); the PGM's first row is the top,
as map_server writes it. Occupied means p > occupied_thresh, free p < free_thresh, unknown
between, with p = (255 - pixel) / 255 (or pixel / 255 when negate is 1).

The distance field gives, for every cell, the distance from its centre to the nearest
occupied cell's boundary (exact for axis-aligned walls); ray casting is exact against the wall
cells' faces (`domain.ray_casting`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import cv2
import numpy as np
from scipy import ndimage

from domain.config import ConfigError, load_yaml
from domain.ray_casting import WallCaster

PGM_OCCUPIED, PGM_FREE, PGM_UNKNOWN = 0, 254, 205


@dataclass
class OccupancyGrid:
    occupied: np.ndarray  # (H, W) bool, row 0 at y = origin_y
    resolution: float  # [m/cell]
    origin: tuple[float, float] = (
        0.0,
        0.0,
    )  # world position of cell (0, 0)'s lower-left corner [m]
    unknown: np.ndarray | None = None  # (H, W) bool
    name: str = "map"

    def __post_init__(self) -> None:
        self.occupied = np.ascontiguousarray(self.occupied, dtype=bool)
        if self.unknown is None:
            self.unknown = np.zeros_like(self.occupied)
        if self.resolution <= 0:
            raise ValueError("resolution must be positive")

    # --- geometry ------------------------------------------------------------------------
    @property
    def height(self) -> int:
        return self.occupied.shape[0]

    @property
    def width(self) -> int:
        return self.occupied.shape[1]

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) [m]."""
        x0, y0 = self.origin
        return x0, x0 + self.width * self.resolution, y0, y0 + self.height * self.resolution

    def world_to_cell(self, x: np.ndarray | float, y: np.ndarray | float) -> tuple:
        """(row, col) integer indices; may lie outside the grid."""
        col = np.floor((np.asarray(x) - self.origin[0]) / self.resolution).astype(np.int64)
        row = np.floor((np.asarray(y) - self.origin[1]) / self.resolution).astype(np.int64)
        return row, col

    def cell_center(self, row: np.ndarray | int, col: np.ndarray | int) -> tuple:
        return (
            self.origin[0] + (np.asarray(col) + 0.5) * self.resolution,
            self.origin[1] + (np.asarray(row) + 0.5) * self.resolution,
        )

    def inside(self, row: np.ndarray, col: np.ndarray) -> np.ndarray:
        return (row >= 0) & (row < self.height) & (col >= 0) & (col < self.width)

    def is_occupied(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
        """Occupied at world points; outside the map counts as free (it is not a wall)."""
        row, col = self.world_to_cell(x, y)
        ok = self.inside(row, col)
        out = np.zeros(np.shape(row), dtype=bool)
        out[ok] = self.occupied[row[ok], col[ok]]
        return out

    # --- distance field ----------------------------------------------------------------
    @cached_property
    def distance(self) -> np.ndarray:
        """(H, W) distance [m] from each cell centre to the nearest occupied cell's boundary,
        0 inside obstacles; cells with no obstacle in the map get the map's diagonal."""
        if not self.occupied.any():
            return np.full(
                self.occupied.shape, math.hypot(self.width, self.height) * self.resolution
            )
        edt = ndimage.distance_transform_edt(~self.occupied) * self.resolution
        return np.where(self.occupied, 0.0, np.maximum(edt - 0.5 * self.resolution, 0.0))

    @cached_property
    def blocked_distance(self) -> np.ndarray:
        """As `distance`, but unknown cells count as obstacles (what planners must avoid)."""
        return self.blocked_distance_refined(1)

    def blocked_distance_refined(self, k: int) -> np.ndarray:
        """`blocked_distance` on cells k times finer (each cell split k x k; fine cell (i, j)
        lies in cell (i // k, j // k)), memoised per k: a look-up at the nearest fine cell is
        within res / (k sqrt 2) of its query point instead of res / sqrt 2."""
        memo = self.__dict__.setdefault("_blocked_distance_refined", {})
        if k not in memo:
            blocked = self.occupied | self.unknown
            if k > 1:
                blocked = np.kron(blocked, np.ones((k, k), dtype=bool))
            if not blocked.any():
                diagonal = math.hypot(self.width, self.height) * self.resolution
                memo[k] = np.full(blocked.shape, diagonal)
            else:
                res = self.resolution / k
                edt = ndimage.distance_transform_edt(~blocked) * res
                memo[k] = np.where(blocked, 0.0, np.maximum(edt - 0.5 * res, 0.0))
        return memo[k]

    def distance_at(self, x: np.ndarray | float, y: np.ndarray | float, *, blocked: bool = False):
        """Distance [m] to the nearest obstacle at world points (nearest cell); 0 off the map
        when `blocked` (planners must stay on the map), the far-away value otherwise."""
        field_ = self.blocked_distance if blocked else self.distance
        row, col = self.world_to_cell(x, y)
        ok = self.inside(row, col)
        out = np.zeros(np.shape(row)) if blocked else np.full(np.shape(row), field_.max())
        out[ok] = field_[row[ok], col[ok]]
        return out

    # --- ray casting ---------------------------------------------------------------------
    @cached_property
    def wall_caster(self) -> WallCaster:
        return WallCaster(self)

    def ray_cast(self, x: float, y: float, angles: np.ndarray, max_range: float) -> np.ndarray:
        """Range [m] along each world angle (any order) from (x, y) to the first occupied cell,
        np.inf when nothing is hit within max_range or the ray leaves the map. Exact."""
        angles = np.asarray(angles, dtype=float)
        if angles.size == 0:
            return np.full(angles.shape, np.inf)
        base = float(angles.flat[0])
        rel = (angles.ravel() - base) % (2 * math.pi)
        order = np.argsort(rel, kind="stable")
        out = np.empty(angles.size)
        out[order] = self.wall_caster.cast(x, y, base + rel[order], max_range)
        return out.reshape(angles.shape)

    # --- files -----------------------------------------------------------------------------
    @classmethod
    def load(cls, yaml_path: str | Path) -> OccupancyGrid:
        """Load a map_server map; a missing or mistyped field stops with the file and field."""
        yaml_path = Path(yaml_path)
        meta = load_yaml(yaml_path)

        def need(key: str, kinds: tuple) -> object:
            if key not in meta:
                raise ConfigError(f"{yaml_path}: {key}: missing required key")
            if not isinstance(meta[key], kinds) or isinstance(meta[key], bool):
                raise ConfigError(f"{yaml_path}: {key}: wrong type {type(meta[key]).__name__}")
            return meta[key]

        image = str(need("image", (str,)))
        resolution = float(need("resolution", (int, float)))  # type: ignore[arg-type]
        origin = need("origin", (list,))
        if len(origin) != 3 or not all(isinstance(v, int | float) for v in origin):  # type: ignore[arg-type]
            raise ConfigError(f"{yaml_path}: origin: expected [x, y, yaw]")
        if abs(float(origin[2])) > 1e-9:  # type: ignore[index]
            raise ConfigError(
                f"{yaml_path}: origin: a rotated map origin (yaw != 0) is not supported"
            )
        negate = int(meta.get("negate", 0))
        occ_th = float(meta.get("occupied_thresh", 0.65))
        free_th = float(meta.get("free_thresh", 0.196))
        image_path = (yaml_path.parent / image).resolve()
        pixels = cv2.imread(str(image_path), cv2.IMREAD_GRAYSCALE)
        if pixels is None:
            raise ConfigError(f"{yaml_path}: image: cannot read {image_path}")
        p = pixels.astype(float) / 255.0 if negate else (255.0 - pixels.astype(float)) / 255.0
        p = np.flipud(p)  # PGM's first row is the top of the map
        occupied = p > occ_th
        unknown = ~occupied & (p >= free_th)
        return cls(
            occupied, resolution, (float(origin[0]), float(origin[1])), unknown, yaml_path.stem
        )  # type: ignore[index]

    def save(self, yaml_path: str | Path, *, ascii_pgm: bool = False) -> Path:
        """Write `<name>.pgm` and `<name>.yaml` (trinary, as map_server's map_saver does);
        `ascii_pgm` writes a plain-text P2 image (for maps kept under version control)."""
        yaml_path = Path(yaml_path)
        pgm_path = yaml_path.with_suffix(".pgm")
        pixels = np.full(self.occupied.shape, PGM_FREE, dtype=np.uint8)
        pixels[self.unknown] = PGM_UNKNOWN
        pixels[self.occupied] = PGM_OCCUPIED
        yaml_path.parent.mkdir(parents=True, exist_ok=True)
        params = [cv2.IMWRITE_PXM_BINARY, 0 if ascii_pgm else 1]
        if not cv2.imwrite(str(pgm_path), np.flipud(pixels), params):
            raise OSError(f"cannot write {pgm_path}")
        yaml_path.write_text(
            f"image: {pgm_path.name}\nresolution: {self.resolution}\n"
            f"origin: [{self.origin[0]}, {self.origin[1]}, 0.0]\n"
            "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
        )
        return yaml_path

    # --- LCM -----------------------------------------------------------------------------
    def to_lcm(self, utime: int):
        from lcmtypes.occupancy_grid_lcmt import occupancy_grid_lcmt

        msg = occupancy_grid_lcmt()
        msg.utime = utime
        msg.name = self.name
        msg.resolution = self.resolution
        msg.origin_x, msg.origin_y = self.origin
        msg.height, msg.width = self.occupied.shape
        cells = np.zeros(self.occupied.shape, dtype=np.int8)
        cells[self.unknown] = -1
        cells[self.occupied] = 100
        msg.num_cells = cells.size
        msg.cells = cells.ravel().tolist()
        msg.valid = True
        return msg

    @classmethod
    def from_lcm(cls, msg) -> OccupancyGrid:
        cells = np.asarray(msg.cells, dtype=np.int8).reshape(msg.height, msg.width)
        return cls(
            cells >= 50, float(msg.resolution), (msg.origin_x, msg.origin_y), cells < 0, msg.name
        )

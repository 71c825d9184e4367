"""Cut a built map down to the part a scenario uses, for the repository: crop to a box, coarsen
the resolution (a cell is a wall if any wall fell into it), optionally close the map by turning
every cell never seen free, and the map's border, into wall (so that the simulated lidar and
bodies meet the same walls the planner avoids), and write it as a plain-text P2 map_server map.

    python -m scenarios.crop_map IN.yaml --out DIR/map.yaml --box X0 X1 Y0 Y1
        [--resolution M] [--unknown-as-wall]
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from domain.occupancy_map import OccupancyGrid
from runtime.cli import UserError, parser, run_main


def crop(
    grid: OccupancyGrid,
    box: tuple[float, float, float, float],
    resolution: float | None = None,
    unknown_as_wall: bool = False,
) -> OccupancyGrid:
    """The part of `grid` inside box = (x0, x1, y0, y1) [m], at `resolution` (a whole multiple
    of the grid's, default the grid's)."""
    x0, x1, y0, y1 = box
    factor = round((resolution or grid.resolution) / grid.resolution)
    if factor < 1 or abs(factor * grid.resolution - (resolution or grid.resolution)) > 1e-9:
        raise ValueError(f"resolution must be a whole multiple of {grid.resolution} m")
    r0, c0 = (int(v) for v in grid.world_to_cell(x0, y0))
    r1, c1 = (int(v) for v in grid.world_to_cell(x1, y1))
    r0, c0 = max(r0, 0), max(c0, 0)
    rows = (min(r1, grid.height) - r0) // factor * factor
    cols = (min(c1, grid.width) - c0) // factor * factor
    if rows <= 0 or cols <= 0:
        raise ValueError(f"box {box} does not overlap the map {grid.extent}")
    assert grid.unknown is not None

    def pool(a: np.ndarray) -> np.ndarray:
        a = a[r0 : r0 + rows, c0 : c0 + cols]
        return a.reshape(rows // factor, factor, cols // factor, factor).any(axis=(1, 3))

    occupied, unknown = pool(grid.occupied), pool(grid.unknown)
    free_seen = ~pool(~(grid.occupied | grid.unknown)) if factor > 1 else None
    if free_seen is not None:  # a coarse cell is free only when every fine cell was
        unknown = ~occupied & (unknown | free_seen)
    unknown &= ~occupied
    if unknown_as_wall:
        occupied, unknown = occupied | unknown, np.zeros_like(unknown)
        occupied[[0, -1], :] = occupied[:, [0, -1]] = True
    x_origin, y_origin = grid.cell_center(r0, c0)
    origin = (
        round(float(x_origin) - 0.5 * grid.resolution, 6),
        round(float(y_origin) - 0.5 * grid.resolution, 6),
    )
    return OccupancyGrid(occupied, factor * grid.resolution, origin, unknown, grid.name)


def main(argv: Sequence[str] | None = None) -> int:
    ap = parser("scenarios.crop_map", __doc__.splitlines()[0])
    ap.add_argument("input", type=Path, help="map_server YAML")
    ap.add_argument("--out", type=Path, required=True, help="map YAML to write (PGM beside it)")
    ap.add_argument("--box", type=float, nargs=4, required=True, metavar=("X0", "X1", "Y0", "Y1"))
    ap.add_argument("--resolution", type=float, default=None, help="cell size [m]")
    ap.add_argument("--unknown-as-wall", action="store_true", help="close the map")
    args = ap.parse_args(argv)
    if not args.input.is_file():
        raise UserError(f"{args.input}: no such file")
    try:
        grid = crop(OccupancyGrid.load(args.input), tuple(args.box), args.resolution,
                    args.unknown_as_wall)  # fmt: skip
        path = grid.save(args.out, ascii_pgm=True)
    except (ValueError, OSError) as exc:
        raise UserError(str(exc)) from None
    print(f"wrote {path} ({grid.width} x {grid.height} cells of {grid.resolution} m)")
    return 0


if __name__ == "__main__":
    run_main(main)

"""Draws the planning tests' own maps (as scenarios/draw_maps.py draws the bundled ones):
`python -m tests.planning.maps.draw_maps` after editing a layout.

- corridor_junction: a 1.5 m corridor that turns 90 degrees to the left after 6 m.
- tight_junction: a 1.2 m corridor turning 90 degrees left after 6 m: the person fits round the
  corner, the pair (taut or slack) does not: the lattice is exhausted, the goal unreachable.
- narrow_doorway: two 4.2 x 4.6 m rooms joined by a 0.3 m gap in the 0.2 m wall between them,
  too narrow for the person (0.4 m wide): a goal in the second room is unreachable.
"""

from __future__ import annotations

from pathlib import Path

from scenarios.draw_maps import draw

HERE = Path(__file__).parent

ROOMS = [(0.2, 4.4, 0.2, 4.8), (4.6, 8.8, 0.2, 4.8)]  # (x_min, x_max, y_min, y_max) [m]
LAYOUTS: dict[str, tuple[tuple[float, float], list[tuple[float, float, float, float]]]] = {
    "corridor_junction": ((8.0, 9.0), [(0.2, 7.8, 0.2, 1.7), (6.3, 7.8, 0.2, 8.8)]),
    "narrow_doorway": ((9.0, 5.0), [*ROOMS, (4.4, 4.6, 2.35, 2.65)]),
    "tight_junction": ((8.0, 9.0), [(0.2, 7.8, 0.2, 1.4), (6.6, 7.8, 0.2, 8.8)]),
}


def main() -> None:
    """Write every layout (the loop of scenarios.draw_maps.main, over these layouts)."""
    for name, (size, free) in LAYOUTS.items():
        print("wrote", draw(size, free, name).save(HERE / name / "map.yaml", ascii_pgm=True))


if __name__ == "__main__":
    main()

"""Occupancy maps: map_server round trip, distances and ray casts against hand-computed values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from domain.config import ConfigError
from domain.occupancy_map import OccupancyGrid
from tests.conftest import SCENARIOS


def _box(res: float = 0.1) -> OccupancyGrid:
    """A 4 m x 3 m box: one-cell walls all round, a 2-cell pillar at cells (10..11, 20..21)."""
    occ = np.zeros((30, 40), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    occ[10:12, 20:22] = True
    unknown = np.zeros_like(occ)
    unknown[25:28, 2:5] = True
    return OccupancyGrid(occ, res, (-1.0, 2.0), unknown, "box")


def test_pgm_yaml_round_trip(tmp_path):
    m = _box()
    for ascii_pgm in (False, True):
        path = m.save(tmp_path / f"box{int(ascii_pgm)}.yaml", ascii_pgm=ascii_pgm)
        back = OccupancyGrid.load(path)
        np.testing.assert_array_equal(back.occupied, m.occupied)
        np.testing.assert_array_equal(back.unknown, m.unknown)
        assert back.resolution == m.resolution and back.origin == m.origin


def test_world_cell_conventions():
    m = _box()
    assert m.world_to_cell(-1.0 + 0.05, 2.0 + 0.05) == (0, 0)
    # pillar cells 20..21 in x (x = 1.0..1.2), 10..11 in y (y = 3.0..3.2)
    assert m.is_occupied(np.array([1.1]), np.array([3.1]))[0]
    assert not m.is_occupied(np.array([0.9]), np.array([3.1]))[0]


def test_distance_field_matches_hand_computed_values():
    m = _box()
    # cell (row 10, col 15): centre x = 0.55, pillar face at x = 1.0 -> 0.45 m
    assert m.distance[10, 15] == pytest.approx(0.45)
    # cell (5, 5): centre (-0.45, 2.55); left wall face x = -0.9, bottom face y = 2.1: 0.45 m
    assert m.distance[5, 5] == pytest.approx(0.45)
    assert m.distance[0, 0] == 0.0
    # unknown cells count only in the planner's field
    assert m.distance[26, 6] > 0.1 and m.blocked_distance[26, 6] == pytest.approx(0.15)


def test_the_refined_field_is_the_same_distance_on_cells_split_in_two():
    m = _box()
    assert m.blocked_distance_refined(1) is m.blocked_distance
    fine = m.blocked_distance_refined(2)
    assert fine.shape == (60, 80) and m.blocked_distance_refined(2) is fine  # memoised
    # fine cell (row 20, col 30): centre (0.525, 3.025), in line with the pillar face x = 1.0
    assert fine[20, 30] == pytest.approx(0.475)
    # fine cell (52, 13): centre (-0.325, 4.625), beside the unknown patch (cells 25..27, 2..4:
    # y 4.5..4.8, x -0.8..-0.5): 0.175 m from its right face
    assert fine[52, 13] == pytest.approx(0.175)
    assert fine[0, 0] == 0.0 and fine[1, 1] == 0.0  # the wall cell (0, 0) split in four


def test_ray_casts_match_geometry():
    m = _box()
    x, y = 0.0, 3.1  # in line with the pillar (y 3.0..3.2)
    r = m.ray_cast(x, y, np.array([0.0, math.pi, math.pi / 2, -math.pi / 2]), 10.0)
    assert r[0] == pytest.approx(1.0, abs=0.01)  # pillar face at x = 1.0
    assert r[1] == pytest.approx(0.9, abs=0.01)  # left wall inner face at x = -0.9
    assert r[2] == pytest.approx(4.9 - 3.1, abs=0.01)  # top wall inner face at y = 4.9
    assert r[3] == pytest.approx(3.1 - 2.1, abs=0.01)  # bottom wall inner face at y = 2.1
    diag = m.ray_cast(0.0, 2.5, np.array([math.atan2(1.0, 1.0)]), 10.0)[0]
    # 45 degrees from (0, 2.5): pillar bottom face y = 3.0 reached at x = 0.5 (< 1.0): misses it,
    # top wall y = 4.9 at x = 2.4 -> range 2.4 * sqrt(2)
    assert diag == pytest.approx(2.4 * math.sqrt(2), abs=0.02)


def test_ray_beyond_max_range_is_no_return():
    m = _box()
    assert np.isinf(m.ray_cast(-0.5, 3.5, np.array([0.0]), 1.0)[0])


def test_bad_map_files_name_the_field(tmp_path):
    m = _box()
    path = m.save(tmp_path / "box.yaml")
    text = path.read_text()
    path.write_text(text.replace("resolution: 0.1\n", ""))
    with pytest.raises(ConfigError, match=r"box.yaml: resolution: missing"):
        OccupancyGrid.load(path)
    path.write_text(text.replace("resolution: 0.1", "resolution: fine"))
    with pytest.raises(ConfigError, match=r"resolution: wrong type"):
        OccupancyGrid.load(path)
    path.write_text(text.replace("image: box.pgm", "image: nothere.pgm"))
    with pytest.raises(ConfigError, match="image: cannot read"):
        OccupancyGrid.load(path)


def test_lcm_round_trip():
    m = _box()
    back = OccupancyGrid.from_lcm(type(m.to_lcm(0)).decode(m.to_lcm(5).encode()))
    np.testing.assert_array_equal(back.occupied, m.occupied)
    np.testing.assert_array_equal(back.unknown, m.unknown)


def march(grid: OccupancyGrid, x: float, y: float, angle: float, max_range: float) -> float:
    """First occupied point along the ray in 0.5 mm steps (slow, obviously right)."""
    t = np.arange(0.0, max_range, 0.0005)
    occ = grid.is_occupied(x + t * math.cos(angle), y + t * math.sin(angle))
    i = int(np.argmax(occ))
    return float(t[i]) if occ[i] else math.inf


def random_poses(grid: OccupancyGrid, n: int, seed: int):
    rng = np.random.default_rng(seed)
    free = np.argwhere(grid.distance > 0.25)
    for r, c in free[rng.integers(len(free), size=n)]:
        x, y = grid.cell_center(r, c)
        yield float(x) + rng.uniform(-0.02, 0.02), float(y) + rng.uniform(-0.02, 0.02), rng


def test_ray_cast_matches_a_fine_march_on_the_paper_map():
    grid = OccupancyGrid.load(SCENARIOS / "paper_doorway" / "map.yaml")
    for x, y, rng in random_poses(grid, 6, seed=1):
        angles = np.sort(rng.uniform(-math.pi, math.pi, 40))
        got = grid.ray_cast(x, y, angles, 12.0)
        want = np.array([march(grid, x, y, a, 12.0) for a in angles])
        # Never later than the march (which can only step past a sliver of a corner)...
        assert np.all(got <= want + 0.001)
        same = np.abs(got - want) <= 0.001
        assert same.mean() > 0.9
        # ...and where earlier, the hit grazes a wall corner: a wall within 1 mm of the point.
        for i in np.flatnonzero(~same):
            px, py = x + got[i] * math.cos(angles[i]), y + got[i] * math.sin(angles[i])
            near = [(px + ex, py + ey) for ex in (-1e-3, 1e-3) for ey in (-1e-3, 1e-3)]
            assert any(bool(grid.is_occupied(*p)) for p in near)


def test_ray_cast_takes_angles_in_any_order():
    grid = OccupancyGrid.load(SCENARIOS / "paper_doorway" / "map.yaml")
    angles = np.random.default_rng(3).uniform(-10, 10, 100)
    order = np.argsort(angles)
    np.testing.assert_allclose(
        grid.ray_cast(4.0, 4.7, angles, 12.0)[order],
        grid.ray_cast(4.0, 4.7, angles[order], 12.0),
        atol=1e-9,
    )

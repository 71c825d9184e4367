"""The leash and the person: still when slack, pulled along the leash when taut, the paper's
tension regression in steady walking, walls stop bodies and record collisions."""

from __future__ import annotations

import numpy as np

from sim.robot import Command
from sim.world import WorldStart
from tests.sim.common import box_grid, drive, make_world


def test_slack_leash_leaves_the_person_still():
    w = make_world(WorldStart(5.0, 5.0, 0.0, 4.2, 5.0), noise=True)
    for k in range(1000):  # 2 s of wandering that keeps the 1.2 m leash slack
        w.step(0.002, Command(0.0, 0.3 if k < 500 else -0.3, 0.4))
    assert w.leash_distance < 1.2
    assert w.person_xy == (4.2, 5.0)
    assert w.person.speed == 0.0
    assert w.measured_tension()[0] < 12.0  # the load cell reads the hanging leash, < F_bar


def test_taut_leash_moves_the_person_along_it():
    w = make_world(WorldStart(5.0, 5.0, 0.0, 3.8, 5.0), noise=True, seed=3)
    samples = []
    for k in range(2500):  # 5 s forward with a gentle left turn
        w.step(0.002, Command(0.6, 0.0, 0.15))
        if k >= 750 and k % 25 == 0:
            ex, ey = w.leash_unit
            pvx, pvy = w.person.velocity
            rvx, rvy, _ = w.robot_velocity
            samples.append(
                (
                    pvx * ex + pvy * ey,
                    -pvx * ey + pvy * ex,
                    rvx * ex + rvy * ey,
                    w.tension,
                    w.leash_distance,
                )
            )
    s = np.array(samples)
    along, across, robot_along, tension, dist = s.T
    assert w.taut
    assert np.all((dist > 1.2) & (dist < 1.3))  # small elasticity beyond l0
    assert 0.35 < along.mean() < 0.8  # walking toward the robot...
    assert abs(along.mean() - robot_along.mean()) < 0.05  # ...at the robot's pace
    assert np.abs(across).mean() < 0.1 * along.mean()  # mostly along the leash
    # Steady walking follows the paper's regression F = 110 v + 16 N within the scatter.
    assert abs(np.mean(tension - (110 * robot_along + 16))) < 12.0
    assert np.all(np.hypot(along, across) <= 0.8 + 1e-9)  # walking speed limit


def test_person_stops_soon_after_the_leash_goes_slack():
    w = make_world(WorldStart(5.0, 5.0, 0.0, 3.8, 5.0), noise=True, seed=1)
    drive(w, 3.0, Command(0.6, 0.0, 0.0))
    assert w.person.speed > 0.3
    drive(w, 1.5, Command(0.0, 0.0, 0.0))
    assert not w.taut
    assert w.person.speed < 0.05  # the paper's slack phase: person speed < 0.05 m/s


def test_walking_into_a_wall_records_a_collision_and_stops_the_robot():
    # Free space ends at x = 9.8: drive the robot into it.
    w = make_world(WorldStart(9.0, 5.0, 0.0, 8.6, 5.0), grid=box_grid(0.2, 9.8, 0.2, 7.8))
    drive(w, 4.0, Command(0.5, 0.0, 0.0))
    assert len(w.robot.collisions) == 1
    c = w.robot.collisions[0]
    assert c.who == 0
    assert abs(c.x - 9.8) < 0.06 and abs(c.y - 5.0) < 0.06
    expected_t = (9.8 - 0.2 - 9.0) / 0.5 + 0.034  # + the filters lag (slack leash)
    assert abs(c.utime * 1e-6 - expected_t) < 0.05
    assert w.robot.x <= 9.8 - 0.2 + 1e-6  # stopped at the wall, not through it
    assert w.robot_velocity[0] == 0.0


def test_person_pulled_into_a_wall_is_stopped_and_counted():
    # The person stands just above a block (x 6..7, y < 1.35); the robot walks off down-right
    # past the block's corner, so the taut leash pulls the person across the block's top.
    grid = box_grid(0.2, 19.8, 0.2, 9.8, size=(20.0, 10.0))
    grid.occupied[: round(1.35 / 0.05), round(6.0 / 0.05) : round(7.0 / 0.05)] = True
    w = make_world(WorldStart(7.5, 1.6, -0.8, 6.3, 1.6), noise=False, grid=grid)
    drive(w, 3.0, Command(0.5, 0.0, 0.0))
    assert len(w.person_body.collisions) == 1 and not w.robot.collisions
    c = w.person_body.collisions[0]
    assert c.who == 1 and 6.0 <= c.x <= 7.0 and abs(c.y - 1.35) < 0.06  # on the top
    assert w.grid.distance_at(*w.person_xy) >= 0.2 - 0.03  # stopped at the wall, not in it

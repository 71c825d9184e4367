"""Person profiles: each one is a valid person, a scenario's sim section picks one (its own
`person:` keys still win), and each profile changes the walk the way its name says."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from domain.config import ConfigError
from domain.se2 import wrap_angle
from sim.config import PERSON_PROFILES, LeashConfig, PersonConfig, SimConfig, sim_config
from sim.person import Person
from sim.randomness import RandomStream
from sim.robot import Command
from sim.world import World, WorldStart
from tests.sim.common import box_grid

DT = 0.002


def world(profile: str, seed: int = 0, noise: bool = True) -> World:
    cfg = sim_config({"profile": profile, "noise": noise}, "test: sim")
    return World(
        cfg,
        box_grid(0.2, 59.8, 0.2, 9.8, size=(60.0, 10.0)),
        WorldStart(3.0, 5.0, 0.0, 1.8, 5.0),
        leash_length=1.2,
        robot_radius=0.2,
        person_radius=0.2,
        seed=seed,
    )


def walk(w: World, seconds: float, cmd: Command) -> np.ndarray:
    """Rows (t, tension, person speed, leash angle phi) every 20 ms while holding `cmd`."""
    out = []
    for k in range(round(seconds / 0.01)):
        w.step(0.01, cmd)
        if k % 2 == 0:
            px, py = w.person_xy
            phi = wrap_angle(w.theta - math.atan2(w.robot.y - py, w.robot.x - px))
            out.append((k * 0.01, w.tension, w.person.speed, phi))
    return np.array(out)


@pytest.mark.parametrize("name", sorted(PERSON_PROFILES))
def test_every_profile_is_a_valid_person(name):
    cfg = sim_config({"profile": name}, "s.yaml: sim")
    assert isinstance(cfg.person, PersonConfig) and cfg.profile == name
    assert 0.3 <= cfg.person.comfortable_speed <= 0.8
    assert 0.2 <= cfg.person.reaction_delay <= 0.6


def test_a_sections_own_person_keys_override_its_profile():
    cfg = sim_config({"profile": "slow", "person": {"max_speed": 0.6}}, "s.yaml: sim")
    assert cfg.person.comfortable_speed == PERSON_PROFILES["slow"]["comfortable_speed"]
    assert cfg.person.max_speed == 0.6
    with pytest.raises(ConfigError, match=r"s.yaml: sim: profile must be one of"):
        sim_config({"profile": "nobody"}, "s.yaml: sim")
    assert sim_config({}, "x") == SimConfig()


def test_the_same_seed_walks_the_same_and_another_does_not():
    cmd = Command(0.6, 0.0, 0.1)
    a, b, c = (walk(world("default", s), 6.0, cmd) for s in (4, 4, 5))
    np.testing.assert_array_equal(a, b)
    assert np.abs(a[:, 3] - c[:, 3]).max() > 0.01


def test_a_slow_walker_resists_a_brisk_pace():
    fast = Command(0.75, 0.0, 0.0)
    slow, default = (walk(world(p, noise=False), 8.0, fast)[200:] for p in ("slow", "default"))
    assert slow[:, 1].mean() > default[:, 1].mean() + 30.0  # [N]


def test_a_resisting_walker_pulls_back_harder():
    cmd = Command(0.5, 0.0, 0.0)
    hard, default = (walk(world(p, noise=False), 8.0, cmd)[200:] for p in ("resisting", "default"))
    dv = 0.5 * 0.8  # roughly the person's speed
    expected = (160.0 - 90.0) * dv + (25.0 - 18.5)
    assert abs(hard[:, 1].mean() - default[:, 1].mean() - expected) < 0.3 * expected


def test_an_offset_walker_keeps_beside_the_robots_track():
    cmd = Command(0.6, 0.0, 0.0)
    offset, default = (walk(world(p, noise=False), 12.0, cmd)[-100:] for p in ("offset", "default"))
    assert 0.15 < offset[:, 3].mean() < 0.45  # [rad], the person walks to the robot's right/left
    assert abs(default[:, 3].mean()) < 0.02


def test_a_swaying_walker_sways_both_ways_and_keeps_to_the_track():
    cfg = dataclasses.replace(
        PersonConfig(**PERSON_PROFILES["swaying"]), wander_angle=0.0, hesitation_rate=0.0
    )
    p = Person(cfg, 0.0, DT, RandomStream(np.random.default_rng(0)), noise=True)
    vy = np.array([p.step(60.0, 0.0)[1] for _ in range(round(20.0 / DT))])[round(2.0 / DT) :]
    assert abs(vy.mean()) < 0.01  # [m/s]: no side preferred
    assert vy.std() > 0.03  # but it does sway


def test_hesitant_stops_last_one_to_two_seconds_and_slow_the_person():
    cfg = dataclasses.replace(PersonConfig(), stop_rate=0.5)
    p = Person(cfg, 0.0, DT, RandomStream(np.random.default_rng(2)), noise=True)
    stops, current, speed_in, speed_out = [], 0.0, [], []
    for _ in range(round(60.0 / DT)):
        p.step(60.0, 0.0)  # a steady 60 N pull straight ahead
        (speed_in if p.stopping > 0 else speed_out).append(p.speed)
        if p.stopping > 0:
            current += DT
        elif current:
            stops.append(current)
            current = 0.0
    assert len(stops) >= 5
    assert all(1.0 - 2 * DT <= s <= 2.0 + 2 * DT for s in stops)
    assert np.mean(speed_in) < 0.6 * np.mean(speed_out)


def test_the_default_person_wanders_but_the_compliant_one_follows_the_leash():
    cmd = Command(0.6, 0.0, 0.0)
    wander = [walk(world("default", s), 20.0, cmd)[250:, 3].std() for s in range(3)]
    compliant = [walk(world("compliant", s), 20.0, cmd)[250:, 3].std() for s in range(3)]
    assert np.mean(wander) > 1.8 * np.mean(compliant)  # leash angle spread [rad]


def test_the_default_persons_arm_gives_way_under_the_pull():
    stretch = {}
    for name in ("default", "compliant"):
        w = world(name, noise=False)
        walk(w, 8.0, Command(0.5, 0.0, 0.0))
        stretch[name] = (w.leash_distance - 1.2, w.spring)
    k = 1.0 / (1.0 / LeashConfig().stiffness + 1.0 / PersonConfig().arm_stiffness)  # in series
    assert stretch["default"][0] == pytest.approx(stretch["default"][1] / k, rel=0.15)
    assert stretch["default"][0] > 3 * stretch["compliant"][0]

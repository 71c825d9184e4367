"""Localization benchmark (issue 4): per-scan time and error against ground truth on synthetic
sim-like runs along the paper_doorway corridor (360-beam scans from the map's ray cast with
1 cm noise and 5 % drop-outs, odometry over-reading distance by 4 % and creeping in heading),
with and without the guided person occluding the scan; and the choice of method measured:
Gauss-Newton tracking vs. correlative-search tracking, and initialisation from a guess
0.5 m / 20 deg off with Gauss-Newton alone vs. correlative search + Gauss-Newton.

    python -m bench.localization [--steps N] [--trials N] [--seed S]
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from bench.common import print_table, stats_ms, write_json
from domain.occupancy_map import OccupancyGrid
from domain.se2 import compose, relative
from evaluation.scan_synth import ANGLE_INCREMENT, ANGLE_MIN, RANGE_MAX, synthetic_scan
from perception.localization import STATUS_OK, LocalizationConfig, Localizer
from perception.scan_matching import scan_to_points
from runtime.cli import parser, run_main

MAP = Path(__file__).resolve().parents[1] / "scenarios" / "paper_doorway" / "map.yaml"
START = (4.0, 4.7, 0.0)


def _truth(steps: int) -> list[tuple[float, float, float]]:
    """Room -> 1.5 m doorway -> corridor (y 3.8..5.6) to x ~ 13.5 at ~0.6 m/s, weaving."""
    return [
        (
            START[0] + 9.5 * k / steps,
            START[1] + 0.25 * math.sin(k / 18),
            0.2 * math.sin(k / 25),
        )
        for k in range(steps)
    ]


def _odometry(truth):
    odom = [(0.0, 0.0, 0.0)]
    for a, b in itertools.pairwise(truth):
        d = relative(a, b)
        odom.append(compose(odom[-1], (1.04 * d[0], 1.04 * d[1], d[2] + math.radians(0.2))))
    return odom


def run_tracking(grid, steps: int, seed: int, *, person: bool, config: LocalizationConfig):
    rng = np.random.default_rng(seed)
    truth = _truth(steps)
    odom = _odometry(truth)
    loc = Localizer(grid, config, START)
    times, et, er, ok = [], [], [], 0
    for k, (t, o) in enumerate(zip(truth, odom, strict=True)):
        utime = k * 100_000
        loc.on_odometry(utime, *o)
        discs = ((t[0] - 1.2 * math.cos(t[2]), t[1] - 1.2 * math.sin(t[2]), 0.2),) if person else ()
        r = synthetic_scan(grid, t, rng, discs=discs)
        t0 = time.perf_counter()
        res = loc.on_scan(utime, r, ANGLE_MIN, ANGLE_INCREMENT, RANGE_MAX)
        times.append(time.perf_counter() - t0)
        et.append(math.hypot(res.x - t[0], res.y - t[1]))
        er.append(abs(math.degrees(res.theta - t[2])))
        ok += res.status == STATUS_OK
    odo_end = compose(START, odom[-1])
    return {
        **stats_ms(times[1:]),  # the first scan runs the initialisation search
        "init_ms": times[0] * 1e3,
        "err_mean_cm": float(np.mean(et) * 100),
        "err_max_cm": float(np.max(et) * 100),
        "rot_mean_deg": float(np.mean(er)),
        "rot_max_deg": float(np.max(er)),
        "ok_fraction": ok / steps,
        "travelled_m": math.hypot(truth[-1][0] - START[0], truth[-1][1] - START[1]),
        "odometry_end_err_cm": math.hypot(odo_end[0] - truth[-1][0], odo_end[1] - truth[-1][1])
        * 100,
    }


def run_sim_world(steps: int, seed: int, config: LocalizationConfig) -> dict | None:
    """The same through the simulator's own world (`sim.world`: its lidar with range-growing
    noise, its drifting leg odometry at 500 Hz, the person it pulls), driven down the corridor
    by a small steering law; None when the sim package is not there."""
    try:
        from domain.scenario import Scenario
        from sim.robot import Command
        from sim.world import World
    except ImportError:
        return None
    scenario = Scenario.load(MAP.parent / "scenario.yaml")
    world = World.from_scenario(scenario, seed=seed)
    loc = Localizer(world.grid, config, START)
    times, et, er, ok = [], [], [], 0
    for _ in range(steps):
        _, y, th = world.robot_pose
        cmd = Command(vx=0.6, omega=-1.5 * (y - START[1]) - 2.0 * th)
        for _tick in range(50):  # 0.1 s of 500 Hz odometry
            world.step(0.002, cmd)
            o = world.odometry
            loc.on_odometry(world.utime, o.x, o.y, o.yaw)
        t = world.robot_pose
        r = world.lidar_ranges()
        t0 = time.perf_counter()
        res = loc.on_scan(world.utime, r, ANGLE_MIN, ANGLE_INCREMENT, world.lidar.cfg.range_max)
        times.append(time.perf_counter() - t0)
        et.append(math.hypot(res.x - t[0], res.y - t[1]))
        er.append(abs(math.degrees(res.theta - t[2])))
        ok += res.status == STATUS_OK
    return {
        **stats_ms(times[1:]),
        "err_mean_cm": float(np.mean(et) * 100),
        "err_max_cm": float(np.max(et) * 100),
        "rot_mean_deg": float(np.mean(er)),
        "rot_max_deg": float(np.max(er)),
        "ok_fraction": ok / steps,
        "travelled_m": math.hypot(t[0] - START[0], t[1] - START[1]),
    }


def run_correlative_tracking(grid, steps: int, seed: int, config: LocalizationConfig):
    """Baseline: track by correlative search alone (0.05 m / 1 deg steps around the odometry
    prediction), no refinement."""
    rng = np.random.default_rng(seed)
    truth = _truth(steps)
    odom = _odometry(truth)
    field = Localizer(grid, config, START).field
    pose, times, et, er = START, [], [], []
    for k, t in enumerate(truth):
        if k:
            pose = compose(pose, relative(odom[k - 1], odom[k]))
        r = synthetic_scan(grid, t, rng)
        t0 = time.perf_counter()
        pts = scan_to_points(r, ANGLE_MIN, ANGLE_INCREMENT, config.range_min, RANGE_MAX)
        best = field.search(
            pts,
            pose,
            xy_window=0.15,
            theta_window=math.radians(5),
            xy_step=0.05,
            theta_step=math.radians(1),
            candidates=1,
            max_points=360,
        )
        pose = best[0][0]
        times.append(time.perf_counter() - t0)
        et.append(math.hypot(pose[0] - t[0], pose[1] - t[1]))
        er.append(abs(math.degrees(pose[2] - t[2])))
    return {
        **stats_ms(times),
        "err_mean_cm": float(np.mean(et) * 100),
        "err_max_cm": float(np.max(et) * 100),
        "rot_mean_deg": float(np.mean(er)),
        "rot_max_deg": float(np.max(er)),
    }


def run_initialisation(grid, trials: int, seed: int, config: LocalizationConfig):
    """Guesses 0.5 m away in a random direction and +-20 deg off, at random poses in the
    start room and corridor: success = within 3 cm and 1 deg."""
    rng = np.random.default_rng(seed)
    truth = _truth(200)
    gn_ok = cs_ok = 0
    gn_t, cs_t = [], []
    for _ in range(trials):
        t = truth[rng.integers(len(truth))]
        a = rng.uniform(-math.pi, math.pi)
        guess = (
            t[0] + 0.5 * math.cos(a),
            t[1] + 0.5 * math.sin(a),
            t[2] + math.radians(20) * rng.choice([-1, 1]),
        )
        r = synthetic_scan(grid, t, rng)
        pts = scan_to_points(r, ANGLE_MIN, ANGLE_INCREMENT, config.range_min, RANGE_MAX)
        loc = Localizer(grid, config, guess)
        t0 = time.perf_counter()
        m = loc.field.refine(pts, guess, iterations=30, sigma=config.sigma_hit)
        gn_t.append(time.perf_counter() - t0)
        gn_ok += _close(m.pose, t)
        loc.on_odometry(0, 0.0, 0.0, 0.0)
        t0 = time.perf_counter()
        res = loc.on_scan(0, r, ANGLE_MIN, ANGLE_INCREMENT, RANGE_MAX)
        cs_t.append(time.perf_counter() - t0)
        cs_ok += res.status == STATUS_OK and _close(res.pose, t)
    return (
        {"method": "Gauss-Newton alone", "success": gn_ok / trials, **_ms(gn_t)},
        {"method": "correlative + Gauss-Newton (ours)", "success": cs_ok / trials, **_ms(cs_t)},
    )


def _close(p, t) -> bool:
    return math.hypot(p[0] - t[0], p[1] - t[1]) < 0.03 and abs(p[2] - t[2]) < math.radians(1)


def _ms(samples):
    s = stats_ms(samples)
    return {"p50_ms": s["p50_ms"], "p95_ms": s["p95_ms"], "max_ms": s["max_ms"]}


def main(argv: Sequence[str] | None = None) -> int:
    ap = parser("bench.localization", __doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=160, help="scans per run (10 Hz) [%(default)s]")
    ap.add_argument("--trials", type=int, default=40, help="initialisation trials [%(default)s]")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    grid = OccupancyGrid.load(MAP)
    cfg = LocalizationConfig()
    rows = []
    for person in (False, True):
        r = run_tracking(grid, args.steps, args.seed, person=person, config=cfg)
        rows.append({"run": f"ours, GN tracking, {'person' if person else 'no person'}", **r})
    sim_row = run_sim_world(args.steps, args.seed, cfg)
    if sim_row is not None:
        rows.append({"run": "ours, sim.world lidar + odometry + person", **sim_row})
    base = run_correlative_tracking(grid, args.steps, args.seed, cfg)
    rows.append({"run": "baseline: correlative tracking, no person", **base})
    cols = ["run", "p50_ms", "p95_ms", "max_ms", "err_mean_cm", "err_max_cm", "rot_mean_deg"]
    cols += ["rot_max_deg", "ok_fraction", "travelled_m", "odometry_end_err_cm"]
    print_table(f"Localization on paper_doorway, {args.steps} scans of 360 beams", rows, cols)
    init = run_initialisation(grid, args.trials, args.seed + 1, cfg)
    print_table(
        f"Initialisation from 0.5 m / 20 deg off ({args.trials} trials)",
        list(init),
        ["method", "success", "p50_ms", "p95_ms", "max_ms"],
    )
    print("targets: <= 5 ms per 360-beam scan, <= 3 cm and <= 1 deg error")
    write_json("localization", {"tracking": rows, "initialisation": list(init)})
    return 0


if __name__ == "__main__":
    run_main(main)

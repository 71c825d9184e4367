"""The no-progress detector on synthetic person trajectories along a known plan."""

from __future__ import annotations

import numpy as np
import pytest

from planning.config import ProgressConfig
from planning.progress import ProgressMonitor

CFG = ProgressConfig()
DT = 0.1  # the planning node's tick [s]


def straight(length: float = 10.0) -> np.ndarray:
    return np.column_stack([np.linspace(0.0, length, 41), np.zeros(41)])


def run(monitor: ProgressMonitor, xs, ys=None) -> list[bool]:
    ys = np.zeros(len(xs)) if ys is None else ys
    out = []
    for k, (x, y) in enumerate(zip(xs, ys, strict=True)):
        monitor.update(k * DT, (float(x), float(y)))
        out.append(monitor.stalled())
    return out


def test_steady_slow_progress_is_not_a_stall():
    mon = ProgressMonitor(CFG)
    mon.reset(straight())
    t = np.arange(0.0, 30.0, DT)
    stalled = run(mon, 0.5 + 0.02 * t)  # 0.2 m per 10 s: slow, but above 0.1 m
    assert not any(stalled)
    assert mon.best == pytest.approx(0.5 + 0.02 * t[-1], abs=1e-9)


def test_standing_still_is_a_stall_after_the_window_not_before():
    mon = ProgressMonitor(CFG)
    mon.reset(straight())
    stalled = run(mon, np.full(round(12.0 / DT), 2.0))
    first = stalled.index(True)
    assert first * DT == pytest.approx(CFG.window_s, abs=DT + 1e-9)
    assert not any(stalled[:first])


def test_toggling_back_and_forth_is_a_stall():
    # +-0.3 m around x = 2 with a 4 s period: motion, but no progress along the plan.
    mon = ProgressMonitor(CFG)
    mon.reset(straight())
    t = np.arange(0.0, 25.0, DT)
    stalled = run(mon, 2.0 + 0.3 * np.sin(2 * np.pi * t / 4.0))
    assert any(stalled) and not any(stalled[: round(10.0 / DT)])
    assert mon.advance_in_window() < CFG.min_advance_m


def test_sideways_motion_makes_no_progress_but_forward_motion_does():
    mon = ProgressMonitor(CFG)
    mon.reset(straight())
    n = round(11.0 / DT)
    assert run(mon, np.full(n, 3.0), np.linspace(0.0, 1.0, n))[-1]  # 1 m sideways: stalled
    mon.reset(straight())
    assert not run(mon, np.linspace(3.0, 3.5, n))[-1]  # 0.5 m along: progress


def test_standing_level_with_the_plan_end_but_beside_it_is_a_stall():
    # The monitor is asked only while the goal is not reached: a person 0.5 m beside the
    # plan's end (pulled there on a cut corner) is not arriving by standing there.
    mon = ProgressMonitor(CFG)
    mon.reset(straight(3.0))
    n = round(12.0 / DT)
    stalled = run(mon, np.full(n, 3.0), np.full(n, 0.5))
    assert mon.best == pytest.approx(mon.length)
    assert stalled[-1] and not any(stalled[: round(CFG.window_s / DT) - 1])


def test_a_path_folding_back_is_followed_not_short_cut():
    # Out 3 m along y = 0, then back along y = 0.4: at (0.5, 0.4) at the start, the person
    # is on the first leg (s ~ 0.5), not 5.5 m along on the return leg.
    out = np.column_stack([np.linspace(0.0, 3.0, 13), np.zeros(13)])
    back = np.column_stack([np.linspace(3.0, 0.0, 13), np.full(13, 0.4)])
    mon = ProgressMonitor(CFG)
    mon.reset(np.vstack([out, back]))
    mon.update(0.0, (0.5, 0.3))
    assert mon.best == pytest.approx(0.5, abs=1e-9)


def test_point_ahead_lies_on_the_plan_beyond_the_progress_at_a_distance():
    mon = ProgressMonitor(CFG)
    mon.reset(straight())
    mon.update(0.0, (2.0, 0.0))
    assert mon.point_ahead((2.0, 0.0), 1.0) == pytest.approx((3.0, 0.0), abs=0.03)
    assert mon.point_ahead((2.0, 0.0), 100.0) == pytest.approx((10.0, 0.0))
    # A person path that goes 0.5 m east and comes back before heading north (a pull out of
    # the way and back): 1 m along it is 0.3 m from the person; 1 m away is on the north leg.
    zigzag = np.array([[2.0, 0.0], [2.5, 0.0], [2.0, 0.3], [2.0, 3.0]])
    mon.reset(zigzag)
    mon.update(0.0, (2.0, 0.0))
    assert mon.point_ahead((2.0, 0.0), 1.0) == pytest.approx((2.0, 1.0), abs=0.05)


def test_a_replaced_plan_continues_the_window_and_a_fresh_one_starts_it():
    mon = ProgressMonitor(CFG)
    mon.reset(straight())
    run(mon, np.full(60, 2.0))  # 6 s standing at x = 2
    mon.reset(straight() + np.array([2.0, 0.0]), keep_window=True)  # replanned from where it stands
    for k in range(60, 101):
        mon.update(k * DT, (2.0, 0.0))
    assert mon.stalled()  # 10 s in one place, over two plans
    mon.reset(straight() + np.array([2.0, 0.0]))  # a recovery: a fresh window
    assert not mon.stalled() and mon.advance_in_window() is None


def test_progress_on_two_plans_adds_up():
    mon = ProgressMonitor(CFG)
    mon.reset(straight())
    for k in range(50):  # 5 s, 0.06 m along
        mon.update(k * DT, (0.06 * k / 49, 0.0))
    mon.reset(straight() + np.array([0.06, 0.5]), keep_window=True)  # replanned from beside
    for k in range(50, 101):  # 5 s, 0.06 m along the new one
        mon.update(k * DT, (0.06 + 0.06 * (k - 50) / 50, 0.5))
    assert mon.advance_in_window() == pytest.approx(0.12, abs=1e-6) and not mon.stalled()


def test_a_restarted_window_waits_a_full_window_again():
    # A recovery restarts the window: a stand-still after it is a stall only window_s later,
    # also when the recovery's replan failed and a later plan continues the window.
    mon = ProgressMonitor(CFG)
    mon.reset(straight())
    stalled = run(mon, np.full(round(11.0 / DT), 2.0))
    assert stalled[-1]
    mon.restart_window()
    t0 = 11.0
    waited = []
    for k in range(round(12.0 / DT)):
        mon.update(t0 + k * DT, (2.0, 0.0))
        if k == 30:
            # the retry's plan, 3 s later, from where the person stands
            mon.reset(straight() + np.array([2.0, 0.0]), keep_window=True)
        waited.append(mon.stalled())
    first = waited.index(True)
    assert first * DT == pytest.approx(CFG.window_s, abs=DT + 1e-9)

"""Which knot of a plan holds at a given time: one definition for control, which executes a
plan's piecewise-constant inputs, and for planning, which starts each solve from the input the
robot executes now (the last plan's at the new state's time).

Times reach both as integer microseconds (message stamps) turned into seconds, and knot times
as float32 message fields or float64 knots. Compared as they are, an elapsed time equal to a
knot falls a hair short of it: (t0 + 100 000 us - t0) * 1e-6 = 0.09999999999999999 < 0.1, so
the previous knot held on. Planning re-plans every 0.1 s, exactly on its knots, so a run of
failed solves (each a stop ramp starting from the last one's first input) told the MPC, at
every tick, that the robot still ran at the speed of the last good plan: it stood, and every
solve from that phantom speed failed (measured: `bench.faults` `garbage_out_of_range`, 50 s
standing). Half a microsecond settles every such tie toward the knot that begins there.
"""

from __future__ import annotations

import numpy as np

TIME_TIE_S = 0.5e-6  # below the stamps' 1 us resolution and float32's rounding of knot times


def knot_at(times: np.ndarray, elapsed_s: float) -> int:
    """The k with times[k] <= elapsed_s < times[k + 1] (ties at a knot: the knot that starts
    there; -1 before times[0], len(times) - 1 from the last on)."""
    return int(np.searchsorted(times, elapsed_s + TIME_TIE_S, side="right")) - 1

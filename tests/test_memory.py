"""Memory check (bench.memory_leak, after Drake's memory_leak.py): lockstep missions run one
after another in one process keep a bounded resident memory, and each has exactly the outcome
of the same mission in a fresh process."""

from __future__ import annotations

import pytest

from bench.memory_leak import (
    DEFAULT_SCENARIO,
    WARMUP_MISSIONS,
    growth_mb_per_mission,
    in_fresh_process,
    missions_in_one_process,
)
from evaluation.mission import Outcome

pytestmark = pytest.mark.slow

MISSIONS = WARMUP_MISSIONS + 2
#: Allowed steady growth per mission [MB]; measured 0.3 MB (open_room, 4 missions). A mission
#: that kept its log, its plans or its solver in memory would grow by tens of MB each time.
MAX_GROWTH_MB = 3.0


# Five open_room missions of ~25 s wall each at load 12.
@pytest.mark.timeout(1200)
def test_missions_in_one_process_keep_memory_bounded_and_equal_a_fresh_process():
    runs = missions_in_one_process(DEFAULT_SCENARIO, 0, MISSIONS)
    fresh = in_fresh_process(DEFAULT_SCENARIO, 0)
    assert fresh["outcome"] == Outcome.SUCCESS
    for run in runs:
        assert run.outcomes == fresh, f"mission {run.index} differs from a fresh process"
    growth = growth_mb_per_mission(runs)
    assert growth <= MAX_GROWTH_MB, [round(r.resident_mb, 1) for r in runs]

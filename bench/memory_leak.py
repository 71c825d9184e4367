"""Memory check, after Drake's memory_leak.py example: N lockstep missions, one after another
in one process, with the resident memory after each; then the same mission in a fresh process,
whose outcome every in-process run must equal (nothing a mission leaves behind may change the
next one).

    python -m bench.memory_leak [--missions 5] [--scenario S] [--seed N]
"""

from __future__ import annotations

import argparse
import gc
import multiprocessing
import os
import tempfile
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from apps.run_lockstep import run_mission
from bench.common import print_table, write_json
from domain.scenario import Scenario

DEFAULT_SCENARIO = "scenarios/open_room"
WARMUP_MISSIONS = 2


def resident_mb() -> float:
    """This process's resident set size now [MB] (Linux /proc; not the peak)."""
    pages = int(Path("/proc/self/statm").read_text().split()[1])
    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20


@dataclass(frozen=True)
class MissionMemory:
    index: int
    outcomes: dict  # the mission's metrics without wall-clock figures
    resident_mb: float  # after the mission and a garbage collection
    wall_s: float


def one_mission(scenario_path: str, seed: int) -> dict:
    """A mission's outcomes (in whatever process calls it), its run folder thrown away."""
    with tempfile.TemporaryDirectory() as tmp:
        return run_mission(Scenario.load(scenario_path), seed, Path(tmp)).outcomes()


def missions_in_one_process(
    scenario_path: str,
    seed: int,
    n: int,
    progress: Callable[[MissionMemory], None] | None = None,
) -> list[MissionMemory]:
    out = []
    for i in range(n):
        wall0 = time.perf_counter()
        outcomes = one_mission(scenario_path, seed)
        gc.collect()
        out.append(MissionMemory(i + 1, outcomes, resident_mb(), time.perf_counter() - wall0))
        if progress is not None:
            progress(out[-1])
    return out


def in_fresh_process(scenario_path: str, seed: int) -> dict:
    """The outcomes of the same mission in a new interpreter (spawned, nothing inherited)."""
    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
        return pool.submit(one_mission, scenario_path, seed).result()


def growth_mb_per_mission(runs: list[MissionMemory]) -> float:
    """Resident growth per mission after the warm-up missions (the first loads the libraries,
    the second still fills caches: +10 MB measured on open_room); a leak grows every time."""
    if len(runs) <= WARMUP_MISSIONS:
        raise ValueError(f"need more than {WARMUP_MISSIONS} missions to measure growth")
    steady = runs[WARMUP_MISSIONS - 1 :]
    return (steady[-1].resident_mb - steady[0].resident_mb) / (len(steady) - 1)


def main() -> None:
    ap = argparse.ArgumentParser(prog="bench.memory_leak", description=__doc__.splitlines()[0])
    ap.add_argument("--missions", type=int, default=5)
    ap.add_argument("--scenario", default=DEFAULT_SCENARIO)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    start_mb = resident_mb()

    def show(m: MissionMemory) -> None:
        print(f"mission {m.index}: {m.outcomes['outcome']}, resident {m.resident_mb:.1f} MB, "
              f"{m.wall_s:.1f} s", flush=True)  # fmt: skip

    runs = missions_in_one_process(args.scenario, args.seed, args.missions, show)
    fresh = in_fresh_process(args.scenario, args.seed)
    rows = [
        {
            "mission": m.index,
            "outcome": m.outcomes["outcome"],
            "resident_mb": m.resident_mb,
            "wall_s": m.wall_s,
            "equals_fresh_process": m.outcomes == fresh,
        }
        for m in runs
    ]
    title = f"memory: {args.missions} lockstep missions of {args.scenario} seed {args.seed}"
    print_table(title, rows, list(rows[0]))
    growth = growth_mb_per_mission(runs)
    print(f"resident before the first mission: {start_mb:.1f} MB; growth per mission after "
          f"the first {WARMUP_MISSIONS}: {growth:.2f} MB")  # fmt: skip
    write_json(
        "memory_leak",
        {
            "scenario": args.scenario,
            "seed": args.seed,
            "resident_before_mb": start_mb,
            "growth_mb_per_mission": growth,
            "rows": rows,
        },
    )


if __name__ == "__main__":
    main()

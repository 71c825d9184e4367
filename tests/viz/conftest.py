"""A short guided run recorded by the lockstep runtime, shared by the export and view tests
(made fresh, never a committed file)."""

from __future__ import annotations

from pathlib import Path

import pytest

from apps.stack import build_nodes
from domain.scenario import Scenario
from evaluation.mission import MissionNode
from runtime.lockstep import LockstepRuntime
from runtime.services import SERVICES
from tests.conftest import SCENARIOS

SHORT_RUN_S = 6.0  # simulated: the goal goes out, plans follow, the pair starts walking


def record_short_run(path: Path, seconds: float = SHORT_RUN_S) -> Path:
    scenario = Scenario.load(SCENARIOS / "open_room" / "scenario.yaml")
    mission = MissionNode(scenario, peers=("sim", "perception", "planning", "control"))
    rt = LockstepRuntime([*build_nodes(scenario, scenario.seed), mission], record=True)
    rt.run_for(seconds)
    rt.stop()
    assert rt.recorded is not None
    rt.recorded = [m for m in rt.recorded if SERVICES[m[1]].logged]
    rt.write_log(path)
    return path


@pytest.fixture(scope="session")
def short_log(tmp_path_factory) -> Path:
    return record_short_run(tmp_path_factory.mktemp("short_run") / "run.lcmlog")

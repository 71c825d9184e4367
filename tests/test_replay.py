"""Golden replay tests (`make replay`, evaluation.replay): each process's outputs against its
committed reference, and checks that the comparison itself would catch a change."""

from __future__ import annotations

import copy

import pytest

from evaluation.replay import (
    CASE,
    PROCESSES,
    REFERENCE_DIR,
    ProcessRun,
    check,
    columns,
    compare,
    read_table,
    run_case,
    service,
    tabulate,
    update,
)

pytestmark = pytest.mark.slow  # an 8 s lockstep mission and three replays: ~35 s at load 10


@pytest.fixture(scope="module")
def replayed():
    return run_case(CASE, PROCESSES)


def test_every_process_matches_its_reference(replayed):
    _, runs = replayed
    diffs = check(runs)
    lines = [line for d in diffs for line in d.summary()]
    assert all(d.ok for d in diffs), "\n".join(["behaviour changed (`make replay-update`)", *lines])
    assert not any(d.inputs_changed for d in diffs)  # the sim, too, feeds what it fed


def test_a_process_alone_reproduces_its_outputs_in_the_full_run(replayed):
    """The stand-ins feed each process exactly what it heard in the whole stack."""
    recording, runs = replayed
    for run in runs:
        in_stack = [
            (t, ch, data)
            for t, _, ch, data in recording.messages
            if service(ch).publisher == run.process
        ]
        assert tabulate(in_stack) == run.table, run.process
        assert sum(len(rows) for rows in run.table.values()) > 50, run.process


def _planning(replayed) -> ProcessRun:
    return next(r for r in replayed[1] if r.process == "planning")


def _shift(run: ProcessRun, channel: str, name: str, by: float) -> dict:
    table = copy.deepcopy(run.table)
    col = 1 + columns(channel).index(name)
    for row in table[channel]:
        row[col] = [v + by for v in row[col]]
    return table


def test_every_plan_shifted_by_three_centimetres_fails(replayed):
    run = _planning(replayed)
    reference = read_table(REFERENCE_DIR / "planning")
    diff = compare("planning", reference, _shift(run, "local_plan", "x", 0.03), run.inputs)
    assert not diff.ok
    x = diff.channels["local_plan"].fields["x"]
    assert x.messages == len(run.table["local_plan"])
    assert x.max_delta == pytest.approx(0.03, abs=1e-4)
    assert set(diff.channels) == {"local_plan"} and set(diff.channels["local_plan"].fields) == {"x"}
    assert any(line.strip().startswith("x: ") for line in diff.summary())


def test_float_rounding_far_below_the_tolerance_passes(replayed):
    run = _planning(replayed)
    reference = read_table(REFERENCE_DIR / "planning")
    assert compare("planning", reference, _shift(run, "local_plan", "x", 1e-7), run.inputs).ok


def test_changed_inputs_and_missing_messages_are_reported(replayed):
    run = _planning(replayed)
    reference = read_table(REFERENCE_DIR / "planning")
    table = copy.deepcopy(run.table)
    del table["local_plan"][-1]
    inputs = {**run.inputs, "map": {"count": 0, "sha256": "0"}}
    diff = compare("planning", reference, table, inputs)
    assert diff.inputs_changed == ["map"]
    assert (diff.channels["local_plan"].ref_count, diff.channels["local_plan"].new_count) == (
        len(run.table["local_plan"]),
        len(run.table["local_plan"]) - 1,
    )


def test_update_writes_references_that_then_check_clean(replayed, tmp_path):
    _, runs = replayed
    first = update(runs, tmp_path)
    assert all(not d.ok for d in first)  # nothing there before: every channel is new
    assert all(d.ok for d in check(runs, tmp_path))
    assert all(d.ok for d in update(runs, tmp_path))

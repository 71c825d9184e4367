"""The person's walk offset (planning.person_walk): estimated from steady taut walking only, and
the local MPC predicts with it."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from domain.model import SLACK, TAUT, ModelParams, Q, person_position, rk4_step, step
from domain.occupancy_map import OccupancyGrid
from planning.config import LocalMpcConfig, SafePlanConfig
from planning.local_mpc import FastLocalPlanner
from planning.person_walk import WalkOffsetConfig, WalkOffsetEstimator
from tests.conftest import SCENARIOS

PARAMS = ModelParams()
RATE = 30.0  # hybrid states per second [Hz]


def walk(delta: float, u: tuple[float, float, float], seconds: float, mode: int = TAUT):
    """Hybrid states of the model's pair with a person walking `delta` off the leash."""
    p = replace(PARAMS, walk_offset=delta)
    q = np.array([0.0, 0.0, 0.0, 0.0, p.leash_length])
    for k in range(round(seconds * RATE)):
        q, _, _ = step(q, np.array(u), TAUT, 1.0 / RATE, p)
        yield k / RATE, Q(*q), mode


@pytest.mark.parametrize("delta", [0.3, -0.15])
def test_a_person_walking_beside_the_track_is_estimated(delta):
    est = WalkOffsetEstimator(WalkOffsetConfig())
    for t, q, mode in walk(delta, (0.6, 0.0, 0.0), 15.0):
        est.update(t, q, mode)
    assert est.offset == pytest.approx(delta, abs=0.02)
    assert est.evidence_s > 5.0


def test_turns_and_a_slack_leash_are_no_evidence():
    est = WalkOffsetEstimator(WalkOffsetConfig())
    for t, q, mode in walk(0.3, (0.5, 0.0, 0.8), 12.0):  # circling: the leash keeps turning
        if t > 2.0:  # once in the circle
            est.update(t, q, mode)
    for t, q, mode in walk(0.3, (0.6, 0.0, 0.0), 10.0, mode=SLACK):
        est.update(t + 10.0, q, mode)
    assert est.offset == 0.0 and est.evidence_s == 0.0
    off = WalkOffsetEstimator(WalkOffsetConfig(enabled=False))
    for t, q, mode in walk(0.3, (0.6, 0.0, 0.0), 10.0):
        off.update(t, q, mode)
    assert off.offset == 0.0


def test_the_estimate_is_bounded():
    est = WalkOffsetEstimator(WalkOffsetConfig(max_offset=0.2))
    for t, q, mode in walk(0.45, (0.6, 0.0, 0.0), 15.0):
        est.update(t, q, mode)
    assert est.offset == pytest.approx(0.2)
    with pytest.raises(ValueError, match="max_offset"):
        WalkOffsetConfig(max_offset=1.2)


def test_the_local_mpc_predicts_the_person_with_the_offset():
    grid = OccupancyGrid.load(SCENARIOS / "open_room" / "map.yaml")
    q = np.array([4.0, 5.0, 0.0, 0.0, PARAMS.leash_length])
    ref = q + np.linspace(0.0, 1.0, 40)[:, None] * np.array([3.0, 0.0, 0.0, 0.0, 0.0])
    mpc = FastLocalPlanner(PARAMS, LocalMpcConfig(), SafePlanConfig())
    person_y = {}
    for delta in (0.0, 0.3):
        mpc.reset()
        mpc.params = replace(PARAMS, walk_offset=delta)
        u_now = np.array([0.6, 0.0, 0.0])
        plan = mpc.solve(q, TAUT, ref, np.ones(len(ref)), grid, t_now=0.0, u_now=u_now)
        assert plan.status == 0, plan.reason
        for k in range(len(plan.inputs)):  # the plan is the offset model's trajectory
            dt = plan.times[k + 1] - plan.times[k]
            nxt = rk4_step(plan.states[k], plan.inputs[k], TAUT, dt, mpc.params)
            assert np.abs(nxt - plan.states[k + 1]).max() < 1e-4
        person_y[delta] = float(person_position(Q(*plan.states[-1]))[1])
    # 2.5 s of walking 0.3 rad off the leash: the person drifts left of the robot's track
    assert person_y[0.3] - person_y[0.0] > 0.1 * math.sin(0.3)

"""The hybrid model against its geometry (architecture §3)."""

from __future__ import annotations

import math
from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

from domain.model import (
    SLACK,
    TAUT,
    ModelParams,
    Q,
    U,
    casadi_person,
    casadi_rates,
    casadi_tension,
    leash_unit,
    next_mode,
    person_position,
    rates,
    step,
    tension_model,
    world_velocity,
)

P = ModelParams()


def _random_inputs(rng: np.random.Generator, n: int) -> np.ndarray:
    return np.column_stack(
        [rng.uniform(0.0, 1.0, n), rng.uniform(-0.3, 0.3, n), rng.uniform(-1.0, 1.0, n)]
    )


def _integrate(q: np.ndarray, u: np.ndarray, mode: int, dt: float, p: ModelParams) -> np.ndarray:
    """Small explicit steps in a fixed mode (no guards), for checking the rates themselves."""
    for _ in range(round(1.0 / dt)):
        q = q + dt * np.array(rates(Q(*q), U(*u), mode, p), dtype=float)
    return q


def test_taut_person_moves_only_along_the_leash():
    rng = np.random.default_rng(1)
    for u in _random_inputs(rng, 20):
        q = np.array([0.0, 0.0, rng.uniform(-3, 3), rng.uniform(-0.8, 0.8), P.leash_length])
        dt = 1e-3
        for _ in range(200):
            xh0 = np.array(person_position(Q(*q)))
            q_next = q + dt * np.array(rates(Q(*q), U(*u), TAUT, P), dtype=float)
            xh1 = np.array(person_position(Q(*q_next)))
            ex, ey = leash_unit(q[2], q[3])
            move = (xh1 - xh0) / dt
            # perpendicular to the leash: zero up to the O(dt) of the Euler step
            assert abs(move[0] * -ey + move[1] * ex) < 5e-3
            q = q_next


def test_taut_person_velocity_is_the_robot_velocity_projected_on_the_leash():
    q = Q(1.0, 2.0, 0.4, 0.3, P.leash_length)
    u = U(0.7, 0.1, 0.3)
    r = rates(q, u, TAUT, P)
    # d/dt x_h from the chain rule, numerically
    eps = 1e-6
    q2 = Q(*(np.array(q) + eps * np.array(r, dtype=float)))
    vh = (np.array(person_position(q2)) - np.array(person_position(q))) / eps
    ex, ey = leash_unit(q.theta, q.phi)
    along = r.x * ex + r.y * ey
    np.testing.assert_allclose(vh, [along * ex, along * ey], atol=1e-5)


def test_slack_person_stays_still_and_l_changes_by_v_dot_e():
    rng = np.random.default_rng(2)
    for u in _random_inputs(rng, 20):
        q0 = np.array([0.0, 0.0, rng.uniform(-3, 3), rng.uniform(-1, 1), 0.8])
        r = rates(Q(*q0), U(*u), SLACK, P)
        vwx, vwy = world_velocity(q0[2], u[0], u[1])
        ex, ey = leash_unit(q0[2], q0[3])
        assert r.l == pytest.approx(vwx * ex + vwy * ey)
        q1 = _integrate(q0, u * 0.2, SLACK, 1e-4, P)
        np.testing.assert_allclose(person_position(Q(*q1)), person_position(Q(*q0)), atol=1e-3)


def test_person_position_is_x_minus_l_e():
    q = Q(3.0, -1.0, 0.5, -0.2, 1.1)
    ex, ey = math.cos(0.7), math.sin(0.7)
    assert person_position(q) == pytest.approx((3.0 - 1.1 * ex, -1.0 - 1.1 * ey))


def test_guards():
    l0, fb = P.leash_length, P.f_bar
    assert next_mode(SLACK, l0, 0.2, fb + 1, P) == TAUT
    assert next_mode(SLACK, l0 - 0.1, 0.2, fb + 1, P) == SLACK  # not yet at full length
    assert next_mode(SLACK, l0, -0.1, fb + 1, P) == SLACK  # moving toward the person
    assert next_mode(SLACK, l0, 0.2, fb - 1, P) == SLACK  # tension below F_bar
    assert next_mode(TAUT, l0, -0.01, fb + 5, P) == SLACK  # robot steps toward the person
    assert next_mode(TAUT, l0, 0.3, fb - 0.5, P) == SLACK  # tension drops
    assert next_mode(TAUT, l0, 0.3, fb + 0.5, P) == TAUT


def test_step_goes_slack_when_the_robot_backs_up_and_taut_again_when_it_pulls():
    q = np.array([0.0, 0.0, 0.0, 0.0, P.leash_length])  # person straight behind
    mode = TAUT
    for _ in range(50):  # walk backwards toward the person for 0.5 s
        q, mode, f = step(q, np.array([-0.4, 0.0, 0.0]), mode, 0.01, P)
    assert mode == SLACK and f == 0.0
    assert q[4] == pytest.approx(P.leash_length - 0.2, abs=1e-6)
    modes = []
    for _ in range(150):
        q, mode, f = step(q, np.array([0.6, 0.0, 0.0]), mode, 0.01, P)
        modes.append(mode)
    assert modes[0] == SLACK and modes[-1] == TAUT
    assert q[4] == pytest.approx(P.leash_length)
    assert f == pytest.approx(P.beta1 * 0.8 * 0.6 + P.beta2)


def test_symbolic_and_numeric_agree():
    rng = np.random.default_rng(3)
    f = casadi_rates(P)
    ft = casadi_tension(P)
    fp = casadi_person(P)
    for _ in range(20):
        q = rng.uniform([-5, -5, -3, -1.5, 0.6], [5, 5, 3, 1.5, 1.2])
        u = _random_inputs(rng, 1)[0]
        delta = rng.uniform(-0.4, 0.4)
        for mode in (SLACK, TAUT):
            num = np.array(rates(Q(*q), U(*u), mode, replace(P, walk_offset=delta)), dtype=float)
            sym = np.array(f(q, u, mode, delta)).ravel()
            np.testing.assert_allclose(sym, num, rtol=1e-12, atol=1e-12)
        assert float(ft(q, u)) == pytest.approx(float(tension_model(Q(*q), U(*u), P)))
        np.testing.assert_allclose(np.array(fp(q)).ravel(), person_position(Q(*q)))


def test_a_person_walking_off_the_leash_settles_beside_the_robots_track():
    delta = 0.3
    p = replace(P, walk_offset=delta)
    q = np.array([0.0, 0.0, 0.0, 0.0, p.leash_length])  # person straight behind
    for _ in range(2000):  # 20 s straight ahead at 0.6 m/s, taut
        q, _, _ = step(q, np.array([0.6, 0.0, 0.0]), TAUT, 0.01, p)
    _, yh = person_position(Q(*q))
    assert yh == pytest.approx(p.leash_length * math.sin(delta), abs=0.01)  # to the left
    q0 = np.array([0.0, 0.0, 0.0, 0.0, P.leash_length])
    assert np.array(rates(Q(*q0), U(0.6, 0.0, 0.0), TAUT, P))[3] == 0.0  # the paper's person


def test_numpy_batches_evaluate_like_single_states():
    rng = np.random.default_rng(4)
    qs = rng.uniform([-5, -5, -3, -1.5, 0.6], [5, 5, 3, 1.5, 1.2], size=(50, 5))
    us = _random_inputs(rng, 50)
    batch = np.array(rates(Q(*qs.T), U(*us.T), TAUT, P))
    for i in range(50):
        single = np.array(rates(Q(*qs[i]), U(*us[i]), TAUT, P), dtype=float)
        np.testing.assert_allclose(batch[:, i], single)


def test_model_is_symbolic_in_casadi():
    q = ca.SX.sym("q", 5)
    expr = ca.vertcat(*person_position(Q(*ca.vertsplit(q))))
    assert expr.shape == (2, 1) and not expr.is_constant()


def test_bad_parameters_are_refused():
    with pytest.raises(ValueError, match="alpha"):
        ModelParams(alpha=(0.8, 0.8, 0.6))

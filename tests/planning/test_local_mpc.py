"""Local MPC (planning.local_mpc, planning.local_mpc_paper): plans respect their constraints on
fixed states, the modes switch where the guards say, and every failure is a safe stop plan."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from control.config import ControlConfig
from domain.model import (
    SLACK,
    TAUT,
    ModelParams,
    Q,
    U,
    leash_speed,
    person_position,
    rk4_step,
    tension_model,
    world_velocity,
)
from domain.occupancy_map import OccupancyGrid
from domain.scenario import Scenario
from planning.config import LocalMpcConfig, SafePlanConfig
from planning.global_planner import GlobalPlannerConfig, PersonGoal, plan_global
from planning.local_mpc import L_TOL, FastLocalPlanner
from planning.local_mpc_paper import PaperLocalPlanner
from planning.mpc_codegen import (
    CodegenError,
    can_compile,
    check_library,
    find_library,
    library_path,
)
from planning.safe_plan import (
    STATUS_OK,
    STATUS_SAFE_STOP,
    LocalPlanResult,
    ramp_down,
    safe_stop_plan,
)
from tests.conftest import SCENARIOS

PARAMS = ModelParams()
CFG = LocalMpcConfig()  # solves outside real-time mode have iteration budgets only
SAFE = SafePlanConfig()
CONTROL = ControlConfig()
GLOBAL = GlobalPlannerConfig()  # lockstep budgets
NEEDS_GCC = pytest.mark.skipif(not can_compile(), reason="no C compiler: nothing compiled")


@pytest.fixture(scope="module")
def grid() -> OccupancyGrid:
    return OccupancyGrid.load(SCENARIOS / "paper_doorway" / "map.yaml")


@pytest.fixture(scope="module")
def fast() -> FastLocalPlanner:
    return FastLocalPlanner(PARAMS, CFG, SAFE)


def line(a: np.ndarray, b: np.ndarray, n: int = 40) -> np.ndarray:
    s = np.linspace(0.0, 1.0, n)[:, None]
    return a + s * (b - a)


def check_plan(
    plan: LocalPlanResult, q0: np.ndarray, grid: OccupancyGrid, u_now: np.ndarray | None = None
) -> None:
    """Every constraint of architecture §4, checked with the model and the map, not the NLP;
    and the input rates within control's acceleration limiter, from the input executed now."""
    p, tol = PARAMS, 1e-4
    assert plan.status == STATUS_OK, plan.reason
    assert plan.is_finite()
    n = len(plan.inputs)
    assert plan.states.shape == (n + 1, 5) and plan.modes.shape == plan.forces.shape == (n + 1,)
    np.testing.assert_allclose(plan.states[0, :2], q0[:2], atol=1e-6)
    u = plan.inputs
    assert np.all(np.abs(u[:, 0]) <= p.max_speed + tol)
    assert np.all(np.abs(u[:, 1]) <= p.max_lateral_speed + tol)
    assert np.all(np.abs(u[:, 2]) <= p.max_yaw_rate + tol)
    assert np.all(np.hypot(u[:, 0], u[:, 1]) <= p.max_speed + tol)
    if u_now is not None:
        du = np.diff(np.vstack([u_now, u]), axis=0)
        h = np.diff(plan.times)
        assert np.all(np.hypot(du[:, 0], du[:, 1]) <= CONTROL.max_accel * h + tol)
        assert np.all(np.abs(du[:, 2]) <= CONTROL.max_yaw_accel * h + tol)
    l = plan.states[:, 4]
    assert np.all(l <= p.leash_length + tol) and np.all(l >= p.min_leash - tol)
    for k in range(1, n + 1):
        q = plan.states[k]
        psi = q[2] - q[3]
        xh, yh = q[0] - q[4] * math.cos(psi), q[1] - q[4] * math.sin(psi)
        # The circles are cell-sized approximations of the walls: allow one cell of the margin.
        need = CFG.obstacles.margin - grid.resolution
        assert grid.distance_at(q[0], q[1], blocked=True) >= p.robot_radius + need, k
        assert grid.distance_at(xh, yh, blocked=True) >= p.person_radius + need, k
    for k in range(n):
        q, uk, mode, f = plan.states[k], u[k], int(plan.modes[k]), plan.forces[k]
        qs, us = Q(*q), U(*uk)
        v_along = float(leash_speed(qs, *world_velocity(qs.theta, us.vx, us.vy)))
        dt = plan.times[k + 1] - plan.times[k]
        if mode == TAUT:
            f_mse = float(tension_model(qs, us, p))
            assert abs(f - f_mse) <= p.sigma + 1e-3 and f >= p.f_bar - 1e-3, k
            assert q[4] >= p.leash_length - L_TOL - tol, k  # taut means a straight leash
            assert v_along >= -1e-3, k  # else the guard would switch to slack
        else:
            assert abs(f) <= 1e-3, k
        residual = np.abs(rk4_step(q, uk, mode, dt, PARAMS) - plan.states[k + 1]).max()
        assert residual < 1e-4, (k, residual)  # the solver's constraint tolerance


def test_straight_run_respects_all_constraints_and_moves(grid, fast):
    fast.reset()
    q = np.array([4.0, 4.7, 0.0, 0.0, 1.2])
    ref = line(q, np.array([7.5, 4.7, 0.0, 0.0, 1.2]))
    u_now = np.zeros(3)  # from standstill: the first inputs ramp up at control's limit
    for i in range(5):  # the first solve is cold, the others warm-started
        plan = fast.solve(q, TAUT, ref, np.ones(len(ref)), grid, t_now=0.1 * i, u_now=u_now)
        check_plan(plan, q, grid, u_now)
        q, u_now = plan.states[1], plan.inputs[0]
    assert np.all(plan.modes == TAUT)
    assert plan.states[-1, 0] > q[0] + 0.8  # it goes somewhere


def test_a_slack_start_nearer_than_min_leash_is_planned_not_refused(grid, fast):
    """A robot nearer its person than min_leash (tracking error after a walk round them): with
    every knot's l >= min_leash the first knot was out of reach and the solve failed; the plan
    keeps l from shrinking."""
    fast.reset()
    l_start = PARAMS.min_leash - 0.03
    q = np.array([6.0, 4.7, 0.0, 0.0, l_start])
    target = np.array([6.6, 4.7, 0.0, 0.0, PARAMS.leash_length])
    plan = fast.solve(q, SLACK, line(q, target), np.zeros(40), grid, t_now=0.0)
    assert plan.status == STATUS_OK, plan.reason
    assert plan.states[1:, 4].min() >= l_start - 1e-6
    assert plan.states[-1, 4] > PARAMS.min_leash  # it stepped back


def test_plan_through_the_first_doorway_keeps_both_footprints_clear(grid, fast):
    fast.reset()
    q = np.array([7.0, 4.9, 0.0, 0.0, 1.2])
    ref = line(q, np.array([10.0, 4.7, 0.0, 0.0, 1.2]))
    for i in range(8):
        plan = fast.solve(q, TAUT, ref, np.ones(len(ref)), grid, t_now=0.1 * i)
        check_plan(plan, q, grid)
        q = plan.states[1]


def test_moving_toward_the_person_plans_slack_knots(grid, fast):
    """The reference says taut, but the target lies toward the person: only slack can do it."""
    fast.reset()
    q = np.array([5.0, 4.7, 0.0, 0.0, 1.2])
    target = np.array([4.4, 4.7, 0.0, 0.0, 0.6])
    plan = fast.solve(q, TAUT, line(q, target), np.ones(40), grid, t_now=0.0)
    check_plan(plan, q, grid)
    assert plan.modes[0] == SLACK and np.all(plan.modes == SLACK)
    assert plan.states[-1, 4] < 1.0  # the leash went slack
    assert plan.states[-1, 0] < q[0] - 0.3


def test_pulling_from_slack_straightens_the_leash_then_goes_taut(grid, fast):
    fast.reset()
    q = np.array([5.0, 4.7, 0.0, 0.0, 0.9])
    ref = line(q, np.array([8.0, 4.7, 0.0, 0.0, 1.2]))
    plan = fast.solve(q, SLACK, ref, np.ones(len(ref)), grid, t_now=0.0)
    check_plan(plan, q, grid)
    first_taut = int(np.argmax(plan.modes == TAUT))
    assert plan.modes[0] == SLACK and first_taut > 0 and np.all(plan.modes[first_taut:] == TAUT)
    assert plan.states[first_taut, 4] >= PARAMS.leash_length - L_TOL  # the guard: l reached l0


def test_start_inside_a_wall_gives_the_safe_stop_plan(grid, fast):
    fast.reset()
    q = np.array([8.0, 3.0, 0.0, 0.0, 1.2])  # inside the wall beside the first doorway
    assert grid.distance_at(8.0, 3.0, blocked=True) == 0.0
    plan = fast.solve(
        q, TAUT, line(q, q + np.array([2.0, 0, 0, 0, 0])), np.ones(40), grid, t_now=0.0
    )
    assert plan.status == STATUS_SAFE_STOP and "collision" in plan.reason
    assert plan.is_finite() and np.all(plan.inputs == 0.0)


def test_nan_state_gives_the_safe_stop_plan(grid, fast):
    q = np.array([4.0, np.nan, 0.0, 0.0, 1.2])
    plan = fast.solve(q, TAUT, line(np.zeros(5), np.ones(5)), np.ones(40), grid, t_now=0.0)
    assert plan.status == STATUS_SAFE_STOP and "non-finite" in plan.reason
    assert plan.is_finite()


def test_a_failed_solve_decelerates_from_the_current_input(grid):
    planner = FastLocalPlanner(PARAMS, CFG, SAFE)
    q = np.array([4.0, 4.7, 0.0, 0.0, 1.2])
    ref = line(q, np.array([7.5, 4.7, 0.0, 0.0, 1.2]))
    first = planner.solve(q, TAUT, ref, np.ones(40), grid, t_now=0.0)
    assert first.status == STATUS_OK and first.inputs[0, 0] > 0.1
    # An impossible reference (a target 50 m away in the wall) cannot be reached in 1 iteration.
    tight = FastLocalPlanner(PARAMS, LocalMpcConfig(max_iterations=1, cold_max_iterations=1), SAFE)
    tight._prev = planner._prev  # the same robot, moving at the first plan's speed
    plan = tight.solve(
        q, TAUT, line(q, q + np.array([50.0, 0, 0, 0, 0])), np.ones(40), grid, t_now=0.05
    )
    assert plan.status == STATUS_SAFE_STOP and "solver failed" in plan.reason
    assert plan.inputs[0, 0] == pytest.approx(first.inputs[0, 0])
    dv = np.abs(np.diff(np.hypot(plan.inputs[:, 0], plan.inputs[:, 1])))
    assert np.all(dv <= SAFE.decel * SAFE.dt + 1e-9) and np.all(plan.inputs[-1] == 0.0)


def test_stop_plans_replaced_on_their_knots_still_ramp_down():
    """Regression (`bench.faults` garbage_out_of_range): planning replaces a failed solve's
    stop ramp every 0.1 s, on the ramp's own knots, and starts the next ramp from the input the
    robot executes then. Elapsed times come from microsecond stamps: 100 000 us * 1e-6 is a hair
    below 0.1, so the first input was read again, and the speed never came down."""
    u, utime = np.array([0.55, -0.03, -0.04]), 14_000_000
    q = np.array([4.7, 4.0, 0.0, 0.0, 1.18])
    for _ in range(round(0.55 / (SAFE.decel * 0.1)) + 1):
        plan = safe_stop_plan(q, SLACK, u, PARAMS, SAFE, "solver failed")
        u = plan.input_at((utime + 100_000 - utime) * 1e-6)
        utime += 100_000
    assert np.all(u == 0.0)


def test_ramp_down_stops_within_the_deceleration_limits():
    u = ramp_down(np.array([0.8, 0.2, -1.0]), SAFE)
    speed = np.hypot(u[:, 0], u[:, 1])
    assert speed[0] == pytest.approx(math.hypot(0.8, 0.2))
    assert np.all(np.diff(speed) <= 1e-12)
    assert np.all(np.abs(np.diff(speed)) <= SAFE.decel * SAFE.dt + 1e-9)
    assert np.all(np.abs(np.diff(u[:, 2])) <= SAFE.yaw_decel * SAFE.dt + 1e-9)
    assert np.all(u[-1] == 0.0)
    # The direction of travel is kept while stopping (no swerve).
    moving = speed > 0
    np.testing.assert_allclose(u[moving, 1] / u[moving, 0], 0.25)


def test_paper_formulation_solves_its_mixed_integer_program(grid):
    """The paper's program, modes as binary variables (bonmin): a valid plan, cold."""
    planner = PaperLocalPlanner(PARAMS, CFG, SAFE)
    q = np.array([4.0, 4.7, 0.0, 0.0, 1.2])
    ref = line(q, np.array([7.5, 4.7, 0.0, 0.0, 1.2]))
    plan = planner.solve(q, TAUT, ref, np.ones(40), grid, t_now=0.0)
    check_plan(plan, q, grid, np.zeros(3))
    assert np.all(plan.modes == TAUT) and plan.states[-1, 0] > q[0] + 0.8


def test_the_paper_program_chooses_slack_where_only_slack_can_reach_the_target(grid):
    """Toward the person the guards forbid taut knots: the integer modes must say slack."""
    planner = PaperLocalPlanner(PARAMS, CFG, SAFE)
    q = np.array([5.0, 4.7, 0.0, 0.0, 1.2])
    target = np.array([4.4, 4.7, 0.0, 0.0, 0.6])
    plan = planner.solve(q, TAUT, line(q, target), np.ones(40), grid, t_now=0.0)
    check_plan(plan, q, grid, np.zeros(3))
    assert np.any(plan.modes == SLACK) and plan.states[-1, 0] < q[0] - 0.2


def test_wall_clock_limits_apply_in_real_time_only(grid):
    """Lockstep solves (realtime False) have iteration budgets only, so a loaded machine
    cannot change a plan; a real-time solve past its deadline is not published."""
    impatient = FastLocalPlanner(PARAMS, LocalMpcConfig(deadline_s=1e-6), SAFE)
    q = np.array([4.0, 4.7, 0.0, 0.0, 1.2])
    ref = line(q, np.array([7.5, 4.7, 0.0, 0.0, 1.2]))
    assert impatient.solve(q, TAUT, ref, np.ones(40), grid, t_now=0.0).status == STATUS_OK
    impatient.reset()
    late = impatient.solve(q, TAUT, ref, np.ones(40), grid, t_now=0.0, realtime=True)
    assert late.status == STATUS_SAFE_STOP
    assert late.details["clock"]  # the clock's fault, not the route's (no recovery for it)


def test_a_solve_stopped_by_the_clock_keeps_the_warm_start(grid):
    """Real time: IPOPT stopped at its wall-clock limit is a safe stop, but the last good
    plan still warm-starts the next solve (a cold start would miss the clock again)."""
    planner = FastLocalPlanner(PARAMS, LocalMpcConfig(deadline_s=1e-6), SAFE)
    q = np.array([4.0, 4.7, 0.0, 0.0, 1.2])
    ref = line(q, np.array([7.5, 4.7, 0.0, 0.0, 1.2]))
    cold = planner.solve(q, TAUT, ref, np.ones(40), grid, t_now=0.0)
    stopped = planner.solve(q, TAUT, ref, np.ones(40), grid, t_now=0.1, realtime=True)
    assert stopped.status == STATUS_SAFE_STOP and "WallTime" in stopped.reason
    assert stopped.details["clock"]
    warm = planner.solve(q, TAUT, ref, np.ones(40), grid, t_now=0.2)
    assert warm.status == STATUS_OK and warm.iterations < cold.iterations


def test_same_inputs_give_bit_identical_plans_whatever_ran_before(grid):
    q = np.array([7.0, 4.9, 0.0, 0.0, 1.2])
    ref = line(q, np.array([10.0, 4.7, 0.0, 0.0, 1.2]))

    def run(planner: FastLocalPlanner) -> list[np.ndarray]:
        planner.reset()
        out, qk = [], q
        for i in range(4):
            plan = planner.solve(qk, TAUT, ref, np.ones(len(ref)), grid, t_now=0.1 * i)
            out += [plan.states, plan.inputs, plan.forces]
            qk = plan.states[1]
        return out

    planner = FastLocalPlanner(PARAMS, CFG, SAFE)
    first = run(planner)
    other = FastLocalPlanner(PARAMS, CFG, SAFE)  # unrelated work in between
    other.solve(q + np.array([0.3, 0.1, 0.2, 0, 0]), TAUT, ref, np.ones(len(ref)), grid, t_now=0.0)
    for a, b in zip(first, run(planner), strict=True):
        assert np.array_equal(a, b)


def test_the_plan_follows_the_references_time_stamps(grid, fast):
    """A global plan that passes its points later asks for a slower local plan; without
    time stamps the arc length at reference_speed stands in."""
    q = np.array([4.0, 4.7, 0.0, 0.0, 1.2])
    ref = line(q, np.array([9.0, 4.7, 0.0, 0.0, 1.2]), 60)
    arc = np.abs(ref[:, 0] - q[0])
    reached = {}
    for speed in (0.3, CFG.reference_speed, 0.9):
        fast.reset()
        plan = fast.solve(q, TAUT, ref, np.ones(len(ref)), grid, t_now=0.0, times=arc / speed)
        check_plan(plan, q, grid, np.zeros(3))
        reached[speed] = plan.states[-1, 0]
    assert reached[0.3] < reached[CFG.reference_speed] < reached[0.9]
    fast.reset()
    default = fast.solve(q, TAUT, ref, np.ones(len(ref)), grid, t_now=0.0)
    assert default.states[-1, 0] == pytest.approx(reached[CFG.reference_speed], abs=1e-6)
    fast.reset()
    bad = fast.solve(q, TAUT, ref, np.ones(len(ref)), grid, t_now=0.0, times=arc[::-1])
    assert bad.status == STATUS_SAFE_STOP and "times" in bad.reason


@NEEDS_GCC
def test_the_build_time_library_plans_what_the_interpreted_nlp_does(grid, fast):
    """`make mpc` compiles the NLP (planning.mpc_codegen); the planner loads the library of
    the NLP it builds, and plans as the interpreted NLP does up to rounding."""
    assert fast.nlp.library is not None, "no compiled NLP: run `make mpc`"
    assert fast.nlp.library.name == library_path(fast.nlp.problem).name
    interpreted = FastLocalPlanner(PARAMS, LocalMpcConfig(compiled=False), SAFE)
    assert interpreted.nlp.library is None
    q = np.array([7.0, 4.9, 0.0, 0.0, 1.2])
    ref = line(q, np.array([10.0, 4.7, 0.0, 0.0, 1.2]))
    fast.reset()
    for t in (0.0, 0.1):  # cold, then warm
        a = fast.solve(q, TAUT, ref, np.ones(len(ref)), grid, t_now=t)
        b = interpreted.solve(q, TAUT, ref, np.ones(len(ref)), grid, t_now=t)
        check_plan(a, q, grid)
        np.testing.assert_allclose(a.states, b.states, atol=1e-6)
        np.testing.assert_allclose(a.inputs, b.inputs, atol=1e-6)


@NEEDS_GCC
def test_a_library_of_another_nlp_is_refused_with_one_log_line(fast, tmp_path, caplog):
    """A library named after this NLP but computing another one (stale, or corrupt) is
    refused, said once; the planner then uses the interpreted NLP."""
    assert fast.nlp.library is not None, "no compiled NLP: run `make mpc`"
    weights = replace(CFG.weights, s_force=2 * CFG.weights.s_force)
    planner = FastLocalPlanner(PARAMS, LocalMpcConfig(weights=weights, compiled=False), SAFE)
    fake = library_path(planner.nlp.problem, tmp_path)
    fake.write_bytes(fast.nlp.library.read_bytes())  # this name, the default NLP inside
    with pytest.raises(CodegenError):
        check_library(planner.nlp.problem, fake)
    with caplog.at_level("WARNING", logger="planning.mpc_codegen"):
        assert find_library(planner.nlp.problem, tmp_path) is None
        assert find_library(planner.nlp.problem, tmp_path) is None
    assert len(caplog.records) == 1 and "does not compute" in caplog.text


def test_a_cold_start_recovers_a_slack_pair_short_of_its_goal():
    """Regression, seen in a multi-process run: the pair stopped 0.7 m short of the goal with
    7 cm of slack; every cold solve hit a 30-iteration cap, so it stopped there for good. That
    was with the paper's S_l on the fixed schedules; without it, a 30-iteration cap fails the
    first schedule and solves the second (24 iterations). The cap is 100 (LocalMpcConfig)."""
    room = OccupancyGrid.load(SCENARIOS / "open_room" / "map.yaml")
    xs = np.arange(2.5, 8.71, 0.25)
    ref = np.column_stack(
        [xs, np.full_like(xs, 4.0), *np.zeros((2, xs.size)), np.full_like(xs, 1.2)]
    )
    q = np.array([7.97, 3.993, 0.006, 0.063, 1.127])
    modes = np.ones(len(ref), dtype=int)
    paper_slack = replace(CFG.weights, s_slack_scheduled=CFG.weights.s_slack)
    capped = FastLocalPlanner(
        PARAMS, LocalMpcConfig(cold_max_iterations=30, weights=paper_slack), SAFE
    )
    assert capped.solve(q, SLACK, ref, modes, room, t_now=0.0).status == STATUS_SAFE_STOP
    planner = FastLocalPlanner(PARAMS, CFG, SAFE)
    first = planner.solve(q, SLACK, ref, modes, room, t_now=0.0)
    assert first.status == STATUS_OK, first.reason
    assert first.states[-1, 0] > q[0] + 0.3  # it pulls on toward the goal
    warm = planner.solve(q, SLACK, ref, modes, room, t_now=0.1)
    assert warm.status == STATUS_OK and warm.iterations < first.iterations


def test_a_pair_already_within_the_margin_is_led_out_not_held():
    # A slack person 1 mm clear of the straight corridor's lower wall cells by the MPC's own
    # measure (so ~0.05 m into the margin d) with the robot ahead. Any plan from there uses
    # more than d of obstacle slack at its first knots; rejected, the robot held still for the
    # rest of the mission (paper_doorway seed 4: 0.055 m beside the side door's jamb). A plan
    # no deeper than the start is accepted, and takes the person away from the wall.
    scenario = Scenario.load(SCENARIOS / "straight_corridor")  # free y in [1.0, 3.0]
    grid = OccupancyGrid.load(scenario.map_path)
    m, g = scenario.model, scenario.goal
    planner = FastLocalPlanner(m, CFG, SAFE)
    y_person = 1.201
    dy = 1.6 - y_person
    q = np.array([2.5, 1.6, 0.0, -math.atan2(dy, math.sqrt(1.15**2 - dy**2)), 1.15])
    assert person_position(Q(*q))[1] == pytest.approx(y_person)
    path = plan_global(grid, q, PersonGoal(g.x, g.y, g.tolerance, g.theta), m, GLOBAL)
    assert path.ok, path.reason
    plan = planner.solve(q, SLACK, path.waypoints, path.modes, grid, t_now=0.0, times=path.times)
    assert plan.status == STATUS_OK, plan.reason
    assert plan.details["obstacle_slack_m"] > CFG.obstacles.margin  # what used to be refused
    person_y = person_position(Q(*plan.states.T))[1]
    assert person_y.min() >= y_person - 1e-3 and person_y[-1] > y_person + 0.05


def _pull_reposition_pull() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A reference like paper_doorway's side door: a taut pull east to x = 3, a slack leg on
    which the robot turns back beside the pull around the standing person, and a pull north
    from where that leg ends."""
    l0 = PARAMS.leash_length
    pull = line(np.array([1.0, 4.0, 0.0, 0.0, l0]), np.array([3.0, 4.0, 0.0, 0.0, l0]), 21)
    # the person stays at (3 - l0, 4): the robot swings from east of them to north
    px, py = 3.0 - l0, 4.0
    psi = np.linspace(0.0, 0.5 * np.pi, 11)[1:]
    radius = np.append(np.full(9, 0.9 * l0), l0)  # straight again where the next pull begins
    back = np.column_stack([px + radius * np.cos(psi), py + radius * np.sin(psi), psi, 0 * psi])
    back = np.column_stack([back, radius])
    north = line(back[-1], back[-1] + np.array([0.0, 2.0, 0.0, 0.0, 0.0]), 11)[1:]
    ref = np.vstack([pull, back, north])
    modes = np.array([TAUT] * len(pull) + [SLACK] * (len(back) - 1) + [TAUT] * (1 + len(north)))
    modes[len(pull) - 1] = SLACK  # the slack leg begins at the pull's last waypoint
    times = np.concatenate(
        [
            np.linspace(0.0, 4.0, len(pull)),
            4.0 + 0.3 * np.arange(1, len(back) + 1),
            7.0 + 0.2 * np.arange(1, len(north) + 1),
        ]
    )
    return ref, modes, times


def test_each_leg_is_followed_to_its_end_before_the_next(fast):
    """Short of a pull's end, the horizon stops there, taut: a target on the slack leg (which
    turns back beside the pull) left the person short of where the plan repositions around
    them (paper_doorway seeds 4 and 5). Short of a repositioning's end, it stops there, slack:
    a target on the next pull cut the leg's curve and the pull began 0.47 m aside
    (long_corridor seed 1). Reached, the next leg comes next."""
    ref, modes, times = _pull_reposition_pull()
    start = ref[modes.tolist().index(TAUT, 21)]  # where the pull north begins
    fast.reset()
    q = np.array([2.4, 4.0, 0.0, 0.0, PARAMS.leash_length])  # 0.6 m short of the pull's end
    along, knot_modes = fast._along(q, ref, modes, times)
    assert along[-1, :2] == pytest.approx([3.0, 4.0])  # the horizon reaches past it: held
    assert (knot_modes == TAUT).all()
    # The robot now 0.1 m from the end (within pull_end_tolerance): on to the slack leg, and
    # at its end (the pull's start), held there while 0.5 m from it.
    q[0] = 2.9
    along, knot_modes = fast._along(q, ref, modes, times)
    assert along[-1, 1] > 4.3 and (knot_modes == SLACK).all()
    q[:3] = [start[0] + 0.45, start[1] - 0.2, 1.0]
    along, knot_modes = fast._along(q, ref, modes, times)
    assert along[-1, :2] == pytest.approx(start[:2]) and (knot_modes == SLACK).all()
    # Within pull_start_tolerance of the pull's start: the pull north is the reference.
    q[:2] = start[:2] + np.array([0.2, 0.0])
    along, knot_modes = fast._along(q, ref, modes, times)
    assert along[-1, 1] > start[1] + 1.0 and knot_modes[-1] == TAUT


def test_a_robot_backing_off_a_pulls_end_stays_on_its_repositioning():
    """Once at a pull's end, the robot comes back toward the standing person to reposition.
    Matched to the pull again (it lies nearer the robot than the swing's first waypoints, the
    person short of where the plan left them), the reference ran east to the pull's end, taut,
    and then back along the swing: the robot stood still between the two for 9 s at a time
    (held-out mit_route_01). The leg begun is the reference, slack from the first knot."""
    ref, modes, times = _pull_reposition_pull()
    l0 = PARAMS.leash_length
    fast = FastLocalPlanner(PARAMS, CFG, SAFE)
    fast._along(np.array([2.9, 4.0, 0.0, 0.0, l0]), ref, modes, times)  # the pull's end reached
    person_x = 2.9 - l0  # the person stands where the pull left them
    q = np.array([2.75, 4.0, 0.0, 0.0, 2.75 - person_x])  # 0.15 m back toward them, slack
    along, knot_modes = fast._along(q, ref, modes, times)
    assert (knot_modes == SLACK).all()
    assert along[1, 1] > 4.05  # on the swing north round the person, not back east on the pull


def test_the_persons_clearance_grows_over_the_horizon_but_only_the_margin_rejects():
    # A pull along a wall with the person 0.075 m clear beyond their radius: more than the
    # margin d (0.05) but less than d plus the growth at the horizon's end (0.21). The plan is
    # accepted, and it leads the person away from the wall as its knots go on.
    grid = OccupancyGrid.load(SCENARIOS / "open_room" / "map.yaml")
    q = np.array([3.0, 0.47, 0.0, 0.0, PARAMS.leash_length])
    clear = grid.distance_at(*person_position(Q(*q)), blocked=True) - PARAMS.person_radius
    assert CFG.obstacles.margin < clear < CFG.obstacles.margin + CFG.obstacles.person_growth
    ref = line(q, np.array([6.0, 0.47, 0.0, 0.0, PARAMS.leash_length]))
    u_now = np.array([0.5, 0.0, 0.0])
    final_y = {}
    for growth in (0.0, CFG.obstacles.person_growth):
        cfg = replace(CFG, obstacles=replace(CFG.obstacles, person_growth=growth))
        mpc = FastLocalPlanner(PARAMS, cfg, SAFE)
        plan = mpc.solve(q, TAUT, ref, np.ones(len(ref)), grid, t_now=0.0, u_now=u_now)
        check_plan(plan, q, grid, u_now)
        final_y[growth] = float(person_position(Q(*plan.states[-1]))[1])
    assert final_y[CFG.obstacles.person_growth] > final_y[0.0] + 0.02  # [m], off the wall


def test_a_passage_narrower_than_the_grown_person_is_walked_not_stood_before():
    # A 0.6 m passage (held-out routes draw them down to 0.62 m): the person walking its
    # middle is 0.1 m clear beyond their radius, more than the margin d but less than d plus
    # the growth. The plan walks on as fast as with no growth at all, and a plan that gives up
    # growth is not rejected. (One cold solve: the stand before a 0.8 m door measured with the
    # growth exactly penalised came from warm-started solves in closed loop, README.)
    occupied = np.zeros((30, 80), dtype=bool)
    occupied[:12, 30:] = True  # y < 1.2 beyond x = 3.0
    occupied[18:, 30:] = True  # y > 1.8 beyond x = 3.0: free y 1.2-1.8, 0.6 m
    grid = OccupancyGrid(occupied, 0.1, (0.0, 0.0))
    clear = 0.3 - PARAMS.person_radius
    assert CFG.obstacles.margin < clear < CFG.obstacles.margin + CFG.obstacles.person_growth
    l0 = PARAMS.leash_length
    q = np.array([3.6 + l0, 1.5, 0.0, 0.0, l0])  # the person at x = 3.6, in the passage
    ref = line(q, np.array([7.5, 1.5, 0.0, 0.0, l0]))
    advance = {}
    for growth in (0.0, CFG.obstacles.person_growth):
        cfg = replace(CFG, obstacles=replace(CFG.obstacles, person_growth=growth))
        plan = FastLocalPlanner(PARAMS, cfg, SAFE).solve(q, TAUT, ref, np.ones(40), grid)
        assert plan.status == STATUS_OK
        assert plan.details["obstacle_slack_m"] <= CFG.obstacles.margin
        advance[growth] = float(plan.states[-1, 0] - q[0])
    assert advance[0.0] > 0.5  # [m] the case goes somewhere
    assert advance[CFG.obstacles.person_growth] > 0.9 * advance[0.0]


def test_every_knot_keeps_the_margin_from_a_small_objects_corner():
    # A pull past a 0.4 m object's top, 0.05 m beyond the robot's radius at the start (the
    # held-out Intel route where the robot's disc touched a small object). The shared circles
    # are spread 0.3 m apart and leave out the corner the knots pass nearest; with each knot's
    # own nearest cell the plan keeps the margin d from the object all along.
    occupied = np.zeros((40, 60), dtype=bool)
    occupied[9:13, 27:31] = True  # x 2.7-3.1, y 0.9-1.3
    grid = OccupancyGrid(occupied, 0.1, (0.0, 0.0))
    q = np.array([1.8, 1.45, 0.0, 0.0, PARAMS.leash_length])
    ref = line(q, np.array([5.0, 1.45, 0.0, 0.0, PARAMS.leash_length]))

    def clearance(plan: LocalPlanResult) -> float:
        """The robot's least clearance from the object's square over the knots [m]."""
        xy = plan.states[1:, :2]
        dx = np.maximum(np.maximum(2.7 - xy[:, 0], xy[:, 0] - 3.1), 0.0)
        dy = np.maximum(np.maximum(0.9 - xy[:, 1], xy[:, 1] - 1.3), 0.0)
        return float(np.hypot(dx, dy).min()) - PARAMS.robot_radius

    shared_only = replace(CFG, obstacles=replace(CFG.obstacles, knot_nearest=False))
    gaps = {}
    for cfg in (CFG, shared_only):
        plan = FastLocalPlanner(PARAMS, cfg, SAFE).solve(q, TAUT, ref, np.ones(40), grid)
        assert plan.status == STATUS_OK
        gaps[cfg.obstacles.knot_nearest] = clearance(plan)
    margin = CFG.obstacles.margin
    assert gaps[True] >= margin - 0.005  # IPOPT's tolerance on the soft rows
    assert gaps[False] < margin - 0.02  # the case is one the shared circles alone miss


def test_a_walk_round_a_standing_person_is_not_put_off():
    """A slack leg round the person where the corridor's walls bring the robot nearer them
    than l0. With the paper's S_l on these fixed schedules (it charges every knot nearer the
    person), the cheapest plan walked later, plan after plan: the robot hung back at l0 (held-out
    aces_route_01 with a hesitant person stood 200 s 0.67 m from its goal). Without it, the
    robot walks the leg at once."""
    scenario = Scenario.load(SCENARIOS / "straight_corridor")  # free y in [1.0, 3.0]
    corridor = OccupancyGrid.load(scenario.map_path)
    l0, (px, py) = PARAMS.leash_length, (4.0, 2.0)
    # East of the person round its north side (0.6 m from them) to its west, then a pull west.
    psi = np.linspace(0.0, np.pi, 21)
    r = np.concatenate([np.linspace(l0, 0.6, 6), np.full(9, 0.6), np.linspace(0.6, l0, 6)])
    theta = psi + 0.5 * np.pi
    leg = np.column_stack([px + r * np.cos(psi), py + r * np.sin(psi), theta, theta - psi, r])
    pull = line(leg[-1], leg[-1] + np.array([-2.0, 0.0, 0.0, 0.0, 0.0]), 11)[1:]
    ref = np.vstack([leg, pull])
    modes = np.array([SLACK] * len(leg) + [TAUT] * len(pull))
    times = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(ref[:, :2], axis=0).T))]) / 0.5
    assert person_position(Q(*ref[10])) == pytest.approx((px, py))

    def walked_in_2s(s_slack: float) -> float:
        cfg = replace(CFG, weights=replace(CFG.weights, s_slack_scheduled=s_slack))
        mpc = FastLocalPlanner(PARAMS, cfg, SAFE, CONTROL)
        q, mode, u_now = ref[0].copy(), SLACK, np.zeros(3)
        q[4] = l0 - 0.01
        for k in range(20):  # 2 s at the node's 10 Hz, each plan's first 0.1 s executed
            plan = mpc.solve(q, mode, ref, modes, corridor, t_now=0.1 * k, times=times, u_now=u_now)
            assert plan.status == STATUS_OK, plan.reason
            u_now = plan.inputs[0]
            q = rk4_step(q, u_now, SLACK, 0.1, PARAMS)
        return float(np.hypot(*(leg[-1, :2] - ref[0, :2])) - np.hypot(*(leg[-1, :2] - q[:2])))

    assert walked_in_2s(CFG.weights.s_slack_scheduled) > 0.4  # [m] nearer the leg's end
    assert walked_in_2s(CFG.weights.s_slack) < 0.2  # the paper's S_l: it hangs back

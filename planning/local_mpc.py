"""The hybrid taut/slack local MPC (architecture §4; Xiao et al. ICRA 2021, section V-B), fast
formulation, and what both formulations share.

Over a horizon of N knots, minimise
    ||q_N - q_target||^2_Q + S_t t + sum_k (||u_k||^2_R + S_F F_k + S_l (l0 - l_k) + S_dF dF_k^2)
    + sum_{k<N} w_track ||p_k - p_ref(t_k)||^2 + penalty * sum(obstacle slack)
subject to q_0 = q_now, the hybrid dynamics of `domain.model` (RK4 over `casadi_rates` with the
knot's mode s_k), the tension band F_MSE(q_k, u_k) -/+ sigma on taut knots and F_k = 0 on slack
ones, the guards (taut knots: l = l0, the robot not moving toward the person, F >= F_bar),
state and input bounds, input-rate bounds equal to control's acceleration limiter (from the
input the robot executes now), and ||x - x_obs|| + e >= d + r + r_obs for robot and person
against the nearest map obstacles (`planning.obstacles`), e >= 0 an exactly penalised slack;
the person's r grows over the horizon by g_k, and the share of it given up costs less
(`slack_cost`).

Choices, and why:
- The reference is the global plan's time parameterisation (`GlobalPath.times`; without it,
  its arc length at `reference_speed`): knot k's reference is where the plan is k dt after
  the robot's nearest point, but never past the end of the leg (a run of one mode) the robot
  has not reached yet (`MpcBase._along`); q_target is the last, the knots' modes and the cold
  start come from the others. Tracking every knot's reference in the cost (`weights.track`) is off:
  measured on paper_doorway it made the robot cut the corner before the side door, and the
  pair stalled there (`bench.local_planning` runs it as a variant).
- Input-rate bounds make the executed motion the planned one: control's limiter moves the
  command at most max_accel per second, so a plan that asks for more is not what the robot
  does (a doorway jamb was hit that way). The cold start is a rollout of the model under the
  same limits, so IPOPT starts with every gap closed.
- Soft obstacles keep every solve feasible (a robot squeezed by tracking error used to fail
  every solve); a plan using more slack than the margin d is rejected (safe stop).
- Budgets: iteration counts always; the wall-clock limits (`*deadline_s`) only when
  `realtime` (multi-process), so lockstep plans depend on their inputs alone.
- Solver: IPOPT, warm-started from the previous plan shifted in time: primal and dual for
  the same mode schedule, primal only for another one (its multipliers mislead IPOPT).
  Where its time goes (CPU time on the guided loop; wall-clock profiles under load blamed
  the exact Hessian): a warm solve of ~4 iterations is ~16 ms, ~3 ms of it Python around
  the solve, nearly all the rest IPOPT with MUMPS (measured on an earlier machine; on the
  2026-12-17 one, ~3.3 iterations and p50 5.9 ms, p95 8.1 ms in bench/local_planning).
  The NLP's functions are C compiled at build time (`make mpc`, `planning.mpc_codegen`; the
  interpreted NLP when no library matches), a measured 0-10 % gain (25 % on 12-17). A
  schedule that failed at the last solve can be retried with fewer iterations
  (`retry_max_iterations`, off by default). A Gauss-Newton Hessian
  for warm starts (`gauss_newton_hessian`) is an option, off: it changed the side-door
  manoeuvre of paper_doorway into a collision of the person with the jamb. FATROP (in CasADi)
  was measured too: ~3x less time per iteration than IPOPT, but from a warm start it took
  ~3x the iterations (it takes no multipliers) and its restoration phase ran to seconds on
  some states; CasADi's sqpmethod with its QP solvers took 80-250 ms per iteration here.
  A distance-field obstacle model and a shorter horizon were not tried.

The two formulations differ only in how s_k is obtained and how the program is solved:
- fast (this module, the default): s_k is a *parameter*, a mode schedule enumerated per solve
  from the reference's modes, the previous plan and the guards; the NLP is smooth, built once
  in SX (`expand`), the horizon fixed by default (free final time is an option; both are
  measured by bench/local_planning), IPOPT with loose tolerances, a warm start from the
  previous solution shifted in time (primal and dual);
- paper (`planning.local_mpc_paper`): s_k binary variables of one mixed-integer program, as
  the paper poses it, free final time, bonmin branch and bound, started from the reference.
Both return a publishable `LocalPlanResult`: on a failed, non-finite or late solve, or a start
in collision, it is the safe stop plan (status 1) with the reason.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

from control.config import ControlConfig
from domain.knots import knot_at
from domain.model import (
    SLACK,
    TAUT,
    ModelParams,
    Q,
    U,
    casadi_person,
    casadi_rates,
    casadi_tension,
    leash_speed,
    person_position,
    rk4,
    rk4_step,
    tension_model,
    world_velocity,
)
from domain.occupancy_map import OccupancyGrid
from domain.se2 import wrap_angle
from planning.config import LocalMpcConfig, SafePlanConfig
from planning.mpc_codegen import find_library
from planning.obstacles import ObstacleSelector
from planning.safe_plan import STATUS_OK, LocalPlanResult, safe_stop_plan

NX, NU = 5, 3
L_TOL = 1e-3  # taut knots keep l within this of l0 (the measured l is noisy) [m]
BIG = 1e3  # an "unbounded" force bound [N]
OUT_OF_TIME = "Maximum_WallTime_Exceeded"  # IPOPT's status at its wall-clock limit
# A plan from a start within the margin may intrude this much beyond the start's own [m]
START_INTRUSION_TOL = 0.01
GN_REGULARISATION = 1.0  # diagonal of the Gauss-Newton Hessian (Levenberg-Marquardt) [-]


def wrap_near(angle: float, ref: float) -> float:
    """`angle` shifted by a multiple of 2 pi to lie within pi of `ref`."""
    return ref + wrap_angle(angle - ref)


@dataclass(frozen=True)
class Layout:
    """Where each quantity sits in w = [w_0, ..., w_{N-1}, z_N, e_N, (t)]: stage k is
    w_k = [z_k, u_k, F_k, e_k, (s_k)], z_k = (q_k, F_{k-1}, u_{k-1}). Carrying the previous
    tension and input in the stage state keeps the S_dF term and the input-rate bounds
    stage-local (what a structure-exploiting solver needs)."""

    knots: int
    integer_modes: bool
    free_time: bool
    Q, F_PREV, U_PREV, U, F, E = 0, 5, 6, 9, 12, 13  # offsets within a stage
    NZ = 9  # stage state z_k
    NE = 3  # obstacle slacks (robot, person, share of the person's growth given up)

    @property
    def stage(self) -> int:
        return self.U + NU + 1 + self.NE + (1 if self.integer_modes else 0)

    @property
    def terminal(self) -> int:
        """Offset of z_N."""
        return self.knots * self.stage

    @property
    def size(self) -> int:
        return self.terminal + self.NZ + self.NE + (1 if self.free_time else 0)

    def stage_index(self, offset: int) -> np.ndarray:
        """Indices of one per-stage quantity in every stage k = 0..N-1."""
        return np.arange(self.knots) * self.stage + offset


@dataclass
class Nlp:
    """One NLP's expressions and bounds; solvers for it are made per option set, on demand
    (the real-time variant adds a wall-clock limit the lockstep one must not have)."""

    problem: dict
    plugin: str
    layout: Layout
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    base_options: dict
    # Rows of g whose bounds a mode schedule sets, one per knot (fast formulation only): the
    # tension band F_k - F_MSE, each followed by the taut guard v . e_l (`schedule_bounds`)
    band_rows: np.ndarray
    library: Path | None = None  # the NLP compiled at build time (planning.mpc_codegen)
    _solvers: dict = field(default_factory=dict)

    @property
    def free_time(self) -> bool:
        return self.layout.free_time

    @property
    def guard_rows(self) -> np.ndarray:
        return self.band_rows + 1

    def solver(self, options: dict) -> ca.Function:
        key = repr(sorted(options.items()))
        if key not in self._solvers:
            opts = {**self.base_options, **options}
            if self.library is None:
                solver = ca.nlpsol("local_mpc", self.plugin, self.problem, opts)
            else:
                opts = {k: v for k, v in opts.items() if k != "expand"}
                solver = ca.nlpsol("local_mpc", self.plugin, str(self.library), opts)
            self._solvers[key] = solver
        return self._solvers[key]


@dataclass
class _Previous:
    """The last successful solution, for the warm start."""

    t: float  # state time it started from [s]
    times: np.ndarray
    states: np.ndarray
    inputs: np.ndarray
    forces: np.ndarray
    modes: np.ndarray
    lam_g: np.ndarray
    lam_x: np.ndarray


def person_growth(cfg: LocalMpcConfig, k: int) -> float:
    """The person's extra clearance at knot k of N (`ObstacleConfig.person_growth`) [m]."""
    return cfg.obstacles.person_growth * k / cfg.knots


def slack_cost(cfg: LocalMpcConfig, e: ca.SX, k: int) -> ca.SX:
    """Knot k's obstacle slacks' cost: the exact penalty on intruding on the margin d (robot
    e_0, person e_1), a lighter one on the share e_2 in [0, 1] of the person's growth given
    up: the growth keeps an uncertain person off walls where there is room, and a passage
    narrower than the grown person is walked, not stood before."""
    obs = cfg.obstacles
    return obs.penalty * (e[0] + e[1]) + obs.growth_penalty * person_growth(cfg, k) * e[2]


def build_nlp(
    params: ModelParams,
    cfg: LocalMpcConfig,
    control: ControlConfig,
    *,
    integer_modes: bool,
    free_time: bool,
    plugin: str = "ipopt",
    base_options: dict | None = None,
) -> Nlp:
    """The NLP of architecture §4 in the stage-wise `Layout`.

    Modes: a parameter schedule s (fast; its rows' bounds are set per solve by
    `FastLocalPlanner.schedule_bounds`), or, with `integer_modes`, binary variables s_k whose
    guards are constraints (the paper's mixed-integer program, for bonmin).
    Obstacles are soft: ||x - x_obs|| + e >= d + r + r_obs with e >= 0 charged at
    `obstacles.penalty` per metre (an exact penalty: e = 0 whenever a collision-free plan
    exists), so that every solve has a feasible point; a plan with e beyond the margin d is
    rejected by the caller. Input-rate bounds are control's acceleration limiter's:
    ||(vx, vy)_k - (vx, vy)_{k-1}|| <= max_accel dt, |omega_k - omega_{k-1}| <= max_yaw_accel dt,
    with u_{-1} the input the robot executes now.

    Parameters: q0 (5), u_prev (3), q_target (5), schedule s (N), reference robot positions
    at knots 1..N-1 (2 x (N-1)), robot and person obstacle circles (3 x K each), with
    `obstacles.knot_nearest` robot and person circles of knots 1..N (3 x N each, one row per
    knot), the fixed horizon (1), the person's walk offset (1, `ModelParams.walk_offset`)."""
    lay = Layout(cfg.knots, integer_modes, free_time)
    n, k_obs, w_ = cfg.knots, cfg.obstacles.count, cfg.weights
    f_rates, f_tension = casadi_rates(params), casadi_tension(params)
    f_person = casadi_person(params)
    l0 = params.leash_length
    p_q0, p_u0, p_target = ca.SX.sym("q0", NX), ca.SX.sym("u_prev", NU), ca.SX.sym("q_tgt", NX)
    p_s = ca.SX.sym("s", n)
    p_ref = ca.SX.sym("ref", 2, n - 1)
    p_obs_r, p_obs_h = ca.SX.sym("obs_r", 3, k_obs), ca.SX.sym("obs_h", 3, k_obs)
    n_near = n if cfg.obstacles.knot_nearest else 0
    p_near_r, p_near_h = ca.SX.sym("near_r", 3, n_near), ca.SX.sym("near_h", 3, n_near)
    p_t = ca.SX.sym("t_fixed")
    p_delta = ca.SX.sym("walk_offset")
    params_vec = ca.vertcat(
        *(p_q0, p_u0, p_target, p_s, ca.vec(p_ref), ca.vec(p_obs_r), ca.vec(p_obs_h)),
        *(ca.vec(p_near_r), ca.vec(p_near_h), p_t, p_delta),
    )
    stages = [ca.SX.sym(f"w{k}", lay.stage) for k in range(n)]
    z_n, e_n = ca.SX.sym("zN", lay.NZ), ca.SX.sym("eN", lay.NE)
    t_var = ca.SX.sym("t") if free_time else None
    horizon = t_var if free_time else p_t
    h = horizon / n

    def z_of(k: int) -> ca.SX:
        return stages[k][: lay.NZ] if k < n else z_n

    def shoot(q: ca.SX, u: ca.SX, s: ca.SX) -> ca.SX:
        return rk4(lambda x: f_rates(x, u, s, p_delta), q, h)

    def obstacle_rows(q: ca.SX, e: ca.SX, k: int) -> list[ca.SX]:
        xh = f_person(q)
        grown = person_growth(cfg, k)
        rows = []
        for obs, near, pos, radius, slack in (
            (p_obs_r, p_near_r, q[:2], params.robot_radius, e[0]),
            (p_obs_h, p_near_h, xh, params.person_radius + grown, e[1] + grown * e[2]),
        ):
            circles = [obs[:, j] for j in range(k_obs)] + ([near[:, k - 1]] if n_near else [])
            for c in circles:
                need = cfg.obstacles.margin + radius + c[2]
                rows.append(ca.sqrt(ca.sumsqr(pos - c[:2]) + 1e-9) + slack - need)
        return rows

    # Stage-wise order: the gap z_{k+1} - F(z_k, u_k) first, then stage k's own rows.
    g: list[ca.SX] = []
    lbg: list[float] = []
    ubg: list[float] = []
    band_rows: list[int] = []

    def add(rows: list[ca.SX] | ca.SX, lo: float, hi: float) -> None:
        for r in [rows] if isinstance(rows, ca.SX) else rows:
            g.append(r)
            lbg.extend([lo] * r.numel())
            ubg.extend([hi] * r.numel())

    cost = 0.0
    s_l = w_.s_slack if integer_modes else w_.s_slack_scheduled
    r_input = ca.diag(ca.DM(w_.r_input))
    speed = params.max_speed
    for k in range(n):
        w = stages[k]
        z = w[: lay.NZ]
        q, u, f = z[:NX], w[lay.U : lay.U + NU], w[lay.F]
        e = w[lay.E : lay.E + lay.NE]
        s = w[lay.E + lay.NE] if integer_modes else p_s[k]
        f_mse = f_tension(q, u)
        v_along = leash_speed(Q(*ca.vertsplit(q)), *world_velocity(q[2], u[0], u[1]))
        add(z_of(k + 1) - ca.vertcat(shoot(q, u, s), f, u), 0.0, 0.0)
        if k == 0:
            add(z - ca.vertcat(p_q0, 0.0, p_u0), 0.0, 0.0)
        if integer_modes:
            # The paper's guards as constraints of the binary s_k: taut knots keep the
            # tension band, F >= F_bar, v . e_l >= 0 and l = l0; slack ones have F = 0.
            l_next = z_of(k + 1)[4]
            add(
                [
                    f - s * (f_mse - params.sigma),
                    s * (f_mse + params.sigma) - f,
                    f - s * params.f_bar,
                    s * v_along,
                    l_next - s * (l0 - L_TOL) - (1 - s) * params.min_leash,
                ],
                0.0,
                ca.inf,
            )
        else:
            # Rows whose bounds the schedule sets per solve (`schedule_bounds`): the tension
            # band and the taut guard v . e_l >= 0; no zero rows, so the NLP stays regular.
            band_rows.append(len(lbg))
            add([f - f_mse, v_along], -ca.inf, ca.inf)
        add(u[0] ** 2 + u[1] ** 2, 0.0, speed**2)
        du = u - z[lay.U_PREV : lay.U_PREV + NU]
        add(du[0] ** 2 + du[1] ** 2 - (control.max_accel * h) ** 2, -ca.inf, 0.0)
        yaw_step = control.max_yaw_accel * h
        add([du[2] - yaw_step, -du[2] - yaw_step], -ca.inf, 0.0)
        if k > 0:
            add(obstacle_rows(q, e, k), 0.0, ca.inf)
            cost += w_.s_dforce * (f - z[lay.F_PREV]) ** 2
            cost += w_.track * ca.sumsqr(q[:2] - p_ref[:, k - 1])
        cost += ca.bilin(r_input, u, u) + w_.s_force * f + s_l * (l0 - q[4])
        cost += slack_cost(cfg, e, k)
    add(obstacle_rows(z_n[:NX], e_n, n), 0.0, ca.inf)
    cost += slack_cost(cfg, e_n, n)
    err = z_n[:NX] - p_target
    cost += ca.bilin(ca.diag(ca.DM(w_.q_terminal)), err, err) + w_.s_time * horizon

    w_all = [*stages, z_n, e_n] + ([t_var] if free_time else [])
    problem = {"x": ca.vertcat(*w_all), "p": params_vec, "f": cost, "g": ca.vertcat(*g)}

    inf = np.inf
    z_lo = [-inf, -inf, -inf, -inf, params.min_leash] + [-inf] * 4
    z_hi = [inf, inf, inf, inf, l0] + [inf] * 4
    share_hi = 1.0 if cfg.obstacles.person_growth > 0.0 else 0.0  # no growth: e_2 is fixed
    u_lo = [-speed, -params.max_lateral_speed, -params.max_yaw_rate, 0.0, 0.0, 0.0, 0.0]
    u_hi = [speed, params.max_lateral_speed, params.max_yaw_rate, BIG, 1.0, 1.0, share_hi]
    mode_lo, mode_hi = ([0.0], [1.0]) if integer_modes else ([], [])
    lbx, ubx = [], []
    for k in range(n):
        # z_0 is pinned by its equality; bounds on it would make a noisy start infeasible.
        lbx += ([-inf] * lay.NZ if k == 0 else z_lo) + u_lo + mode_lo
        ubx += ([inf] * lay.NZ if k == 0 else z_hi) + u_hi + mode_hi
    lbx += [*z_lo, 0.0, 0.0, 0.0]
    ubx += [*z_hi, 1.0, 1.0, share_hi]
    if free_time:
        lbx.append(cfg.min_horizon_s)
        ubx.append(cfg.max_horizon_s)
    options = dict(base_options or {})
    if integer_modes:
        options["discrete"] = [False] * lay.size
        for i in lay.stage_index(lay.E + lay.NE):
            options["discrete"][int(i)] = True
    return Nlp(
        problem,
        plugin,
        lay,
        np.array(lbx),
        np.array(ubx),
        np.array(lbg, float),
        np.array(ubg, float),
        options,
        np.array(band_rows, dtype=int),
    )


def gauss_newton_hessian(problem: dict) -> ca.Function:
    """The Lagrangian's Hessian without the constraints' curvature: lam_f times the cost's
    (constant: the cost is quadratic) Hessian, plus a diagonal that keeps the steps of the
    variables the cost does not weigh short (a Levenberg-Marquardt term; with 1e-6 IPOPT
    wandered for 100+ iterations from a cold start). The exact Hessian differentiates the
    RK4 shooting twice (67k SX instructions, ~2 ms a call, measured); this one costs
    nothing to evaluate. For warm starts only (`LocalMpcConfig.hessian`): from one, IPOPT
    takes about as many iterations with it as with the exact one; cold starts 2-3x more."""
    x, p, f, g = problem["x"], problem["p"], problem["f"], problem["g"]
    lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", g.numel())
    hess = lam_f * ca.hessian(f, x)[0] + GN_REGULARISATION * ca.SX.eye(x.numel())
    return ca.Function(
        "nlp_hess_l",
        [x, p, lam_f, lam_g],
        [ca.triu(hess)],
        ["x", "p", "lam_f", "lam_g"],
        ["triu_hess_gamma_x_x"],
    )


class MpcBase:
    """Reference, obstacle selection, checks and packaging shared by both formulations."""

    name = "mpc"

    def __init__(
        self,
        params: ModelParams,
        cfg: LocalMpcConfig,
        safe: SafePlanConfig,
        control: ControlConfig | None = None,
    ) -> None:
        self.params = params
        self.cfg = self._own_config(cfg)
        self.safe = safe
        self.control = control or ControlConfig()  # its limiter bounds the input rates
        self._selector: ObstacleSelector | None = None
        self._prev: _Previous | None = None
        self._failed: list[np.ndarray] = []  # schedules the last solve tried in vain
        self._ref_key: int | None = None
        self._ref_index = 0
        self._switch_done = -1  # the last mode switch of the reference the robot reached
        self.nlp = self._build_nlp()

    @staticmethod
    def _own_config(cfg: LocalMpcConfig) -> LocalMpcConfig:
        """The configuration this formulation solves with (all of cfg by default)."""
        return cfg

    # --- interface -----------------------------------------------------------------------
    def reset(self) -> None:
        """Forget the warm start and the progress along the reference."""
        self._prev = None
        self._failed = []
        self._ref_key = None
        self._ref_index = 0
        self._switch_done = -1

    def solve(
        self,
        q_now: np.ndarray,
        mode_now: int,
        reference: np.ndarray,
        ref_modes: np.ndarray,
        grid: OccupancyGrid,
        *,
        t_now: float | None = None,
        times: np.ndarray | None = None,
        u_now: np.ndarray | None = None,
        realtime: bool = False,
    ) -> LocalPlanResult:
        """A plan from q_now along the (M, 5) `reference` (with (M,) modes and, optionally,
        (M,) `times` [s] at which the global plan passes its points; None: its arc length at
        `reference_speed`). `t_now` [s] is the state's time, used to shift the warm start;
        `u_now` the input the robot executes now (default: this planner's last plan's at
        t_now), where the input-rate bounds start. `realtime` False (lockstep): the budgets
        are iteration counts only, so the plan depends on the inputs alone; True: wall-clock
        limits apply too and a late plan is not published. Always returns a publishable plan."""
        start = time.perf_counter()  # measured for the record only, unless realtime
        q = np.asarray(q_now, dtype=float).copy()
        u_exec = self._input_now(t_now) if u_now is None else np.asarray(u_now, dtype=float)
        if not np.isfinite(u_exec).all():
            u_exec = np.zeros(NU)
        if not np.isfinite(q).all() or mode_now not in (SLACK, TAUT):
            return self._fail(q, mode_now, u_exec, "non-finite state or bad mode", start)
        ref = np.asarray(reference, dtype=float)
        if ref.ndim != 2 or ref.shape[1] != NX or len(ref) == 0 or not np.isfinite(ref).all():
            return self._fail(q, mode_now, u_exec, "bad reference", start)
        ref_times = self._reference_times(ref, times)
        if ref_times is None:
            return self._fail(q, mode_now, u_exec, "bad reference times", start)
        mode_now = self._effective_mode(q, mode_now)
        q[4] = self._start_leash(float(q[4]), mode_now)
        if self._selector is None or self._selector.grid is not grid:
            self._selector = ObstacleSelector(grid, self.cfg.obstacles)
            self._prev = None
        if (reason := self._start_collision(q, grid)) is not None:
            return self._fail(q, mode_now, u_exec, reason, start)
        along, knot_modes = self._along(q, ref, np.asarray(ref_modes, dtype=int), ref_times)
        result = self._solve(q, int(mode_now), u_exec, along, knot_modes, t_now, realtime)
        result.solve_time_ms = (time.perf_counter() - start) * 1e3
        if result.status == STATUS_OK and not result.is_finite():
            result.status, result.reason = 1, "non-finite solution"
        intrusion = float(result.details.get("obstacle_slack_m", 0.0))
        if result.status == STATUS_OK and intrusion > self._allowed_intrusion(q):
            result.status = 1
            result.reason = f"plan intrudes {intrusion:.3f} m on an obstacle"
        if result.status != STATUS_OK:
            if not result.details.get("out_of_time"):
                # A solve stopped by the clock (real time only) says nothing against the last
                # good plan: it keeps warm-starting, where a cold start would miss the clock
                # again on a loaded machine (measured: plans failed for tens of seconds).
                self._prev = None
            clock = bool(result.details.get("out_of_time"))
            return self._fail(q, mode_now, u_exec, result.reason, start, result, clock=clock)
        if realtime and result.solve_time_ms > 1e3 * self.deadline_s:
            # Too late to publish, but a valid solution: it still warm-starts the next solve.
            reason = f"late solve ({result.solve_time_ms:.0f} ms)"
            return self._fail(q, mode_now, u_exec, reason, start, result, clock=True)
        return result

    def _effective_mode(self, q: np.ndarray, mode: int) -> int:
        """A slack leash shorter than l0 by less than the robot closes within one knot,
        accelerating from rest at control's limit (a h^2 / 2), is planned as taut: the guards
        switch it within that knot, and a plan that must end its slack phase exactly at l0
        creeps there ever slower (each replan halves the gap, measured in lockstep)."""
        h = self.cfg.horizon_s / self.cfg.knots
        if mode == SLACK and self.params.leash_length - q[4] < 0.5 * self.control.max_accel * h**2:
            return TAUT
        return mode

    def _start_leash(self, measured: float, mode: int) -> float:
        """The leash length l the plan starts from: the model's, l = l0 when taut (the
        measurement is noisy) and l <= l0 when slack."""
        return self.params.leash_length if mode == TAUT else min(measured, self.params.leash_length)

    def _fail(
        self,
        q: np.ndarray,
        mode: int,
        u_now: np.ndarray,
        reason: str,
        start: float,
        failed: LocalPlanResult | None = None,
        *,
        clock: bool = False,
    ) -> LocalPlanResult:
        """The safe stop plan in place of a plan that cannot be trusted; `clock` (kept in
        `details["clock"]`): the wall clock, not the plan, was at fault (real time only)."""
        mode = mode if mode in (SLACK, TAUT) else TAUT
        plan = safe_stop_plan(q, mode, u_now, self.params, self.safe, reason)
        plan.solver = f"{self.name}/safe_stop"
        plan.details["clock"] = clock
        if failed is not None:
            plan.iterations = failed.iterations
        plan.solve_time_ms = (time.perf_counter() - start) * 1e3
        return plan

    # --- for subclasses ------------------------------------------------------------------
    @property
    def deadline_s(self) -> float:
        """A slower solve is late (real-time mode only) [s]."""
        raise NotImplementedError

    def _build_nlp(self) -> Nlp:
        raise NotImplementedError

    def _solve(
        self,
        q: np.ndarray,
        mode: int,
        u_now: np.ndarray,
        along: np.ndarray,
        knot_modes: np.ndarray,
        t_now: float | None,
        realtime: bool,
    ) -> LocalPlanResult:
        raise NotImplementedError

    def _parameters(
        self,
        q: np.ndarray,
        u_now: np.ndarray,
        along: np.ndarray,
        schedule: np.ndarray,
        horizon: float,
        guess_states: np.ndarray,
    ) -> np.ndarray:
        """The parameter vector; obstacles are picked near the guessed robot/person paths."""
        person = np.column_stack(person_position(Q(*guess_states.T)))
        assert self._selector is not None
        target = along[-1]
        obs_r = self._selector.select(np.vstack([guess_states[:, :2], target[None, :2]]))
        obs_h = self._selector.select(person)
        near = [np.zeros((0, 3))] * 2
        if self.cfg.obstacles.knot_nearest:
            near = [self._selector.nearest_each(pts[1:]) for pts in (guess_states[:, :2], person)]
        ref_xy = along[1:-1, :2].T.ravel(order="F")
        circles = [c.T.ravel(order="F") for c in (obs_r, obs_h, *near)]
        return np.concatenate(
            [q, u_now, target, schedule, ref_xy, *circles, [horizon, self.params.walk_offset]]
        )

    def _unpack(self, w: np.ndarray, lay: Layout, schedule: np.ndarray, horizon: float) -> tuple:
        """(states, inputs, forces, modes, times, obstacle slack) of a solution vector."""
        n = lay.knots
        stages = w[: lay.terminal].reshape(n, lay.stage)
        terminal = w[lay.terminal : lay.terminal + lay.NZ + lay.NE]
        states = np.vstack([stages[:, :NX], terminal[:NX]])
        inputs = stages[:, lay.U : lay.U + NU]
        forces = np.append(stages[:, lay.F], stages[-1, lay.F])
        if lay.integer_modes:
            schedule = np.round(stages[:, lay.E + lay.NE])
        modes = np.append(schedule, schedule[-1]).astype(np.int8)
        times = np.linspace(0.0, horizon, n + 1)
        # The deepest intrusion on the margin d: the person's two slacks beyond its growth.
        e = np.vstack([stages[:, lay.E : lay.E + lay.NE], terminal[-lay.NE :]])
        growth = [person_growth(self.cfg, k) for k in range(n + 1)]
        intrusion = np.maximum(e[:, 0], e[:, 1] - (1.0 - e[:, 2]) * growth)
        return states, inputs, forces, modes, times, float(intrusion.max())

    def _pack_guess(
        self,
        lay: Layout,
        guess: tuple,
        u_now: np.ndarray,
        schedule: np.ndarray,
        horizon: float | None,
    ) -> np.ndarray:
        states, inputs, forces = guess
        n = lay.knots
        f_prev = np.concatenate([[0.0], forces[: n - 1]])
        u_prev = np.vstack([u_now, inputs[: n - 1]])
        cols = [states[:n], f_prev, u_prev, inputs, forces[:n], np.zeros((n, lay.NE))]
        if lay.integer_modes:
            cols.append(schedule)
        stages = np.column_stack(cols)
        parts = [stages.ravel(), states[n], forces[n - 1 : n], inputs[n - 1], np.zeros(lay.NE)]
        if horizon is not None:
            parts.append([horizon])
        return np.concatenate(parts)

    def _guess(
        self,
        q: np.ndarray,
        along: np.ndarray,
        horizon: float,
        schedule: np.ndarray,
        u_now: np.ndarray,
    ) -> tuple:
        """A cold start that is a trajectory of the model: from q_now, each knot's input
        steers toward the reference's next knot, clipped to the input bounds and to control's
        acceleration limits from u_now, and the model (in the schedule's modes) integrates it.
        Only the guards may be violated, so IPOPT starts with closed gaps."""
        n, p, c = self.cfg.knots, self.params, self.control
        h = horizon / n
        states = np.zeros((n + 1, NX))
        inputs = np.zeros((n, NU))
        forces = np.zeros(n + 1)
        states[0] = q
        u_prev = np.asarray(u_now, dtype=float)
        lo = np.array([-p.max_speed, -p.max_lateral_speed, -p.max_yaw_rate])
        longest = max(p.leash_length, q[4])  # a stretched taut start keeps its l
        for k in range(n):
            qk, taut = states[k], schedule[k] > 0.5
            gain = np.array(p.alpha[:3]) if taut else np.ones(3)
            dx, dy = along[k + 1, :2] - qk[:2]
            cth, sth = math.cos(qk[2]), math.sin(qk[2])
            body = np.array([cth * dx + sth * dy, -sth * dx + cth * dy, along[k + 1, 2] - qk[2]])
            u = np.clip(body / (h * gain), lo, -lo)
            du = u - u_prev
            planar = math.hypot(du[0], du[1])
            if planar > c.max_accel * h:
                du[:2] *= c.max_accel * h / planar
            du[2] = np.clip(du[2], -c.max_yaw_accel * h, c.max_yaw_accel * h)
            u = u_prev + du
            speed = math.hypot(u[0], u[1])
            if speed > p.max_speed:
                u[:2] *= p.max_speed / speed
            inputs[k] = u_prev = u
            mode = TAUT if taut else SLACK
            nxt = rk4_step(qk, u, mode, h, p)
            nxt[4] = max(qk[4], p.leash_length) if taut else min(max(nxt[4], p.min_leash), longest)
            states[k + 1] = nxt
            if taut:
                forces[k] = max(float(tension_model(Q(*qk), U(*u), p)), p.f_bar)
        forces[n] = forces[n - 1]
        return states, inputs, forces

    # --- shared steps --------------------------------------------------------------------
    def _input_now(self, t_now: float | None) -> np.ndarray:
        """What the robot executes now: the last plan's input at this time (zeros if none)."""
        if self._prev is None:
            return np.zeros(NU)
        elapsed = 0.0 if t_now is None else t_now - self._prev.t
        k = knot_at(self._prev.times, elapsed)
        if k >= len(self._prev.inputs) or not np.isfinite(elapsed):
            return np.zeros(NU)
        return self._prev.inputs[max(k, 0)].copy()

    def _start_collision(self, q: np.ndarray, grid: OccupancyGrid) -> str | None:
        xh, yh = person_position(Q(*q))
        if float(grid.distance_at(q[0], q[1], blocked=True)) < self.params.robot_radius:
            return "start invalid: robot footprint in collision"
        if float(grid.distance_at(xh, yh, blocked=True)) < self.params.person_radius:
            return "start invalid: person footprint in collision"
        return None

    def _allowed_intrusion(self, q: np.ndarray) -> float:
        """The obstacle slack a plan from q may use [m]: the margin d, or what q itself
        already uses of it (plus START_INTRUSION_TOL), whichever is more. A pair that tracking
        error brought within d of a wall is led out by a plan no deeper than where it stands;
        with d alone every plan from there was rejected and the robot held still for the rest
        of the mission (paper_doorway seed 4: 0.055 m for the person beside the jamb)."""
        assert self._selector is not None
        need = self.cfg.obstacles.margin
        pos = np.array([q[:2], person_position(Q(*q))], dtype=float)
        circles = self._selector.nearest_each(pos)
        radius = np.array([self.params.robot_radius, self.params.person_radius])
        gap = np.hypot(*(circles[:, :2] - pos).T) - circles[:, 2] - radius
        start = max(0.0, float(np.max(need - gap)))
        return max(need, start + START_INTRUSION_TOL)

    def _toward_person(self, q: np.ndarray, target: np.ndarray) -> bool:
        """The target lies closer to the person than l0: the robot must move toward the
        person, which the guards make slack."""
        person = np.array(person_position(Q(*q)))
        return bool(np.linalg.norm(target[:2] - person) < self.params.leash_length - L_TOL)

    def _reference_times(self, ref: np.ndarray, times: np.ndarray | None) -> np.ndarray | None:
        """The reference's time stamps: the global plan's, or (none given) its arc length at
        `reference_speed`. None if given ones are not finite and non-decreasing."""
        if times is None or len(times) == 0:  # no stamps (e.g. a planner that gives none)
            seg = np.linalg.norm(np.diff(ref[:, :2], axis=0), axis=1)
            return np.concatenate([[0.0], np.cumsum(seg)]) / self.cfg.reference_speed
        t = np.asarray(times, dtype=float).reshape(-1)
        if t.shape != (len(ref),) or not np.isfinite(t).all() or np.any(np.diff(t) < 0):
            return None
        return t

    def _along(
        self, q: np.ndarray, ref: np.ndarray, ref_modes: np.ndarray, ref_times: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The reference as the knots should follow it: (N+1, 5) states, q_now first, then
        where the global plan is k dt after the pair's nearest reference point (the last
        one is q_target, the path's end near the goal), and the plan's mode at each knot.

        A leg ends where the plan switches mode: a pull (taut) ends where the robot stops and
        then repositions around the standing person, a repositioning (slack) where the robot
        starts the next pull, in the direction it leaves the person. Until the robot has
        reached that waypoint (within `pull_end_tolerance`, `pull_start_tolerance`), the
        reference stops at it, in the leg's mode, and is not matched beyond it. A horizon
        reaching past the end of a pull put q_target on the slack leg, which turns back beside
        the pull: the robot aimed short of the pull's end, or matched the slack leg early, and
        the person was left 0.3-0.5 m short of where the plan repositions around them
        (paper_doorway seeds 4 and 5: the next pull ran them into the side door's jamb); one
        reaching past the end of a slack leg cut its curve, and the pull began 0.47 m aside and
        pulled the person into a door's jamb (long_corridor seed 1)."""
        modes_given = len(ref_modes) == len(ref)
        # Progress is searched near the last match, so that a path passing the same place
        # twice (a slack repositioning) is followed in order; a new reference is searched whole.
        lo, hi = max(self._ref_index - 5, 0), min(self._ref_index + 80, len(ref))
        if id(ref) != self._ref_key:
            self._ref_key, lo, hi = id(ref), 0, len(ref)
            # switches before the pair's place on a new reference are behind it
            ends = self._switches(ref_modes) if modes_given else np.zeros(0, int)
            before = ends[ends < self._nearest(q, ref, 0, len(ref))]
            self._switch_done = int(before[-1]) if before.size else -1
        end = self._switch_ahead(q, ref, ref_modes) if modes_given else None
        if end is not None:
            hi = min(hi, end + 1)
        # Nor is it matched before a leg it has begun: a robot backing away from a pull's end
        # to reposition was matched to the pull again, whose reference ran forward to the end
        # and then back along the repositioning; between the two it stood still, slack, for
        # 9 s until the progress monitor replanned (held-out mit_route_01, four times).
        lo = max(lo, self._switch_done)
        i0 = self._nearest(q, ref, lo, hi)
        self._ref_index = i0
        n = self.cfg.knots
        t_k = ref_times[i0] + self.cfg.horizon_s * np.arange(1, n + 1) / n
        if end is not None:
            t_k = np.minimum(t_k, ref_times[end])
        # Angles unwrapped along the reference, then shifted within pi of q_now.
        unwrapped = ref.copy()
        unwrapped[:, 2:4] = np.unwrap(ref[:, 2:4], axis=0)
        ahead_q = np.column_stack([np.interp(t_k, ref_times, unwrapped[:, i]) for i in range(NX)])
        for i in (2, 3):
            ahead_q[:, i] += wrap_near(ahead_q[0, i], q[i]) - ahead_q[0, i]
        idx = np.searchsorted(ref_times, t_k).clip(0, len(ref) - 1)
        if end is not None:
            idx = np.minimum(idx, end - 1)  # up to the leg's end: its mode
        modes = ref_modes[idx] if modes_given else np.full(n, TAUT)
        return np.vstack([q, ahead_q]), modes.astype(float)

    @staticmethod
    def _nearest(q: np.ndarray, ref: np.ndarray, lo: int, hi: int) -> int:
        """Index in [lo, hi) of the reference point nearest the pair, robot and person: the
        robot's position alone matches a slack repositioning that ends beside where it began,
        or the slack leg back beside the pull before it, to the wrong part of the plan (the
        robot then went straight for the plan's end and the person was never pulled; measured
        on a recovery's plan)."""
        ref_person = np.column_stack(person_position(Q(*ref[lo:hi].T)))
        gap = np.linalg.norm(ref[lo:hi, :2] - q[:2], axis=1)
        gap += np.linalg.norm(ref_person - np.array(person_position(Q(*q))), axis=1)
        return lo + int(np.argmin(gap))

    @staticmethod
    def _switches(ref_modes: np.ndarray) -> np.ndarray:
        """Indices of the waypoints where the reference's mode changes (a leg begins)."""
        return np.flatnonzero(ref_modes[1:] != ref_modes[:-1]) + 1

    def _switch_ahead(self, q: np.ndarray, ref: np.ndarray, ref_modes: np.ndarray) -> int | None:
        """The first mode switch the robot has not reached yet (None: none is left); one the
        robot stands within its tolerance of counts as reached from now on."""
        ends = self._switches(ref_modes)
        for j in ends[ends > self._switch_done]:
            pull_end = ref_modes[j] == SLACK
            tol = self.cfg.pull_end_tolerance if pull_end else self.cfg.pull_start_tolerance
            if math.hypot(*(ref[j, :2] - q[:2])) > tol:
                return int(j)
            self._switch_done = int(j)
        return None


def _same_schedule(a: np.ndarray, b: np.ndarray) -> bool:
    """`a` is `b`, or `b` one knot later (the horizon moved on by about a knot)."""
    return bool(np.array_equal(a, b) or np.array_equal(a[:-1], b[1:]))


def fast_solver_options(
    cfg: LocalMpcConfig, *, warm: bool, realtime: bool, retry: bool = False
) -> dict:
    """IPOPT options measured fastest on bench/local_planning: loose tolerances suffice (a plan
    is replaced 0.1 s later); a warm start begins with a small barrier parameter. Iteration
    caps always (`retry`: the smaller one of a schedule that failed last time); a wall-clock
    limit only in real time. A warm solve may stop at an acceptable iterate
    (`warm_acceptable_iterations`; by default it converges, from its own barrier start to its
    own complementarity tolerance: `warm_mu_init`, `warm_complementarity_tol`). MUMPS without
    its permuting scaling (a maximum-weight matching computed at every factorisation): the same
    iterations and solutions to rounding (cost within 5e-12 on 432 solves of paper_doorway),
    p50 4.4 -> 3.7 ms."""
    warm_cap = cfg.retry_max_iterations if retry else cfg.max_iterations
    opts: dict = {
        "ipopt.max_iter": warm_cap if warm else cfg.cold_max_iterations,
        "ipopt.tol": 1e-4,
        "ipopt.acceptable_tol": 1e-2,
        "ipopt.acceptable_iter": cfg.warm_acceptable_iterations if warm else 2,
        "ipopt.mumps_permuting_scaling": 0,
    }
    if realtime:
        opts["ipopt.max_wall_time"] = cfg.deadline_s if warm else cfg.cold_deadline_s
    if warm:
        opts.update(
            {
                "ipopt.warm_start_init_point": "yes",
                "ipopt.mu_init": cfg.warm_mu_init,
                "ipopt.compl_inf_tol": cfg.warm_complementarity_tol,
                "ipopt.warm_start_bound_push": 1e-6,
                "ipopt.warm_start_mult_bound_push": 1e-6,
            }
        )
    return opts


QUIET_IPOPT = {"expand": True, "print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes"}


class FastLocalPlanner(MpcBase):
    """Fixed mode schedules (enumerated, guard-consistent) as parameters and bounds, expand,
    IPOPT warm-started from the previous solution shifted in time."""

    name = "ipopt-schedule"

    @property
    def deadline_s(self) -> float:
        return self.cfg.deadline_s

    def _start_leash(self, measured: float, mode: int) -> float:
        """Taut, the person is planned where they are measured, up to the model's
        `max_stretch` beyond l0 where leash and arm give under the pull, and keeps that l over
        the horizon (the sim's person trailed 0.15 m at 60 N through `paper_doorway`'s side
        door: planned at l0, they stood 0.15 m nearer the robot than in truth, and the jamb
        they walked into looked clear)."""
        l0 = self.params.leash_length
        if mode != TAUT:
            return min(measured, l0)
        return min(max(measured, l0), l0 + self.params.max_stretch)

    def _build_nlp(self) -> Nlp:
        nlp = build_nlp(
            self.params,
            self.cfg,
            self.control,
            integer_modes=False,
            free_time=self.cfg.free_final_time,
            base_options=QUIET_IPOPT,
        )
        if self.cfg.compiled:
            nlp.library = find_library(nlp.problem)
        return nlp

    @functools.cached_property
    def _warm_hessian(self) -> dict:
        """Solver options for warm starts: the Gauss-Newton Hessian when configured."""
        if self.cfg.hessian != "gauss-newton":
            return {}
        return {"hess_lag": gauss_newton_hessian(self.nlp.problem)}

    def _solver(self, *, warm: bool, realtime: bool, retry: bool = False) -> ca.Function:
        opts = fast_solver_options(self.cfg, warm=warm, realtime=realtime, retry=retry)
        return self.nlp.solver({**opts, **self._warm_hessian} if warm else opts)

    @functools.cached_property
    def _rows(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Indices of the per-knot schedule rows in g (band, guard) and of l_k, F_k in w."""
        lay = self.nlp.layout
        l_idx = np.append(lay.stage_index(lay.Q + 4)[1:], lay.terminal + 4)
        f_idx = lay.stage_index(lay.F)
        return self.nlp.band_rows, self.nlp.guard_rows, l_idx, f_idx

    def schedule_bounds(self, schedule: np.ndarray, l_start: float) -> tuple:
        """(lbx, ubx, lbg, ubg) for a mode schedule from a leash length `l_start`: taut
        knots get l = l0 (or the stretched l_start they keep), the tension band F_MSE -/+
        sigma, F >= F_bar and v . e_l >= 0; slack knots F = 0 and l <= l0. Slack
        knots that lead to a taut one straighten the leash: they too keep v . e_l >= 0 (with
        the input-rate bounds, the optimum was otherwise to back up toward the person to
        gain speed for the switch, and a nearly straight leash never straightened)."""
        p, taut, nlp = self.params, schedule.astype(bool), self.nlp
        band, guard, l_idx, f_idx = self._rows
        lbx, ubx, lbg, ubg = nlp.lbx.copy(), nlp.ubx.copy(), nlp.lbg.copy(), nlp.ubg.copy()
        lbg[band] = np.where(taut, -p.sigma, -np.inf)
        ubg[band] = np.where(taut, p.sigma, np.inf)
        straightening = np.zeros_like(taut)
        if taut.any():
            straightening[: int(np.argmax(taut))] = True
        lbg[guard] = np.where(taut | straightening, 0.0, -np.inf)
        lbx[f_idx] = np.where(taut, p.f_bar, 0.0)
        ubx[f_idx] = np.where(taut, BIG, 0.0)
        # l_k for k = 1..N follows the mode of the interval ending there; slack, no nearer than
        # min_leash, or than a start already nearer (tracking error, a person stepping up).
        lbx[l_idx] = np.where(taut, p.leash_length - L_TOL, min(p.min_leash, l_start))
        ubx[l_idx] = max(p.leash_length, l_start)
        return lbx, ubx, lbg, ubg

    def schedules(
        self,
        q: np.ndarray,
        mode: int,
        target: np.ndarray,
        knot_modes: np.ndarray,
        h: float,
        u_now: np.ndarray,
    ) -> list[np.ndarray]:
        """Candidate mode schedules, most promising first, each consistent with the guards at
        the start (from slack with l < l0 the leash needs some knots to straighten first).
        When the target lies closer to the person than l0, the robot must move toward the
        person, which the guards make slack: all slack comes first. Then the reference's
        modes (the global plan's intent), the previous plan's shifted, all taut, all slack."""
        n = self.cfg.knots
        reach = 0
        gap = self.params.leash_length - q[4]
        if mode == SLACK and gap > L_TOL:
            reach = min(self._knots_to_straighten(q, u_now, gap, h), n)

        def fix(s: np.ndarray) -> np.ndarray:
            s = s.astype(float)
            s[:reach] = SLACK
            return s

        cands = [np.full(n, float(SLACK))] if self._toward_person(q, target) else []
        cands.append(fix(self._defer_slack(knot_modes, mode)))
        if self._prev is not None:
            cands.append(fix(np.append(self._prev.modes[1:-1], self._prev.modes[-2])))
        cands.append(fix(np.full(n, float(TAUT))))
        cands.append(np.full(n, float(SLACK)))
        out: list[np.ndarray] = []
        for s in cands:
            if not any(np.array_equal(s, o) for o in out):
                out.append(s)
        return out

    def _knots_to_straighten(self, q: np.ndarray, u_now: np.ndarray, gap: float, h: float) -> int:
        """Knots a slack robot needs to pull `gap` of leash straight, accelerating away from
        the person from its speed along the leash now at control's limit, up to max_speed."""
        v_world = world_velocity(q[2], u_now[0], u_now[1])
        v = max(float(leash_speed(Q(*q), *v_world)), 0.0)
        covered, k = 0.0, 0
        while covered < gap:
            k += 1
            v = min(v + self.control.max_accel * h, self.params.max_speed)
            covered += v * h
        return k

    def _defer_slack(self, knot_modes: np.ndarray, mode: int) -> np.ndarray:
        """The reference's modes with a taut -> slack switch in the horizon's second half
        postponed past it: the receding horizon meets it again, nearer, where the switch
        is well posed (a late switch asks the robot to stop and back up within a few knots,
        which the solver was measured to need ~60 iterations for, ~3 when nearer)."""
        s = knot_modes.astype(float).copy()
        n = len(s)
        if mode == TAUT and s[0] == TAUT:
            first_slack = int(np.argmax(s == SLACK)) if np.any(s == SLACK) else n
            if first_slack >= self.cfg.defer_slack_after * n:
                s[first_slack:] = TAUT
        return s

    def _warm_guess(self, q: np.ndarray, t_now: float | None, horizon: float) -> tuple | None:
        prev = self._prev
        if prev is None:
            return None
        elapsed = 0.0 if t_now is None else max(t_now - prev.t, 0.0)
        if elapsed > 0.5 * prev.times[-1]:
            return None
        n = self.cfg.knots
        tk = np.linspace(0.0, horizon, n + 1) + elapsed
        states = np.column_stack([np.interp(tk, prev.times, prev.states[:, i]) for i in range(NX)])
        states[0] = q
        mid = prev.times[:-1]
        inputs = np.column_stack([np.interp(tk[:-1], mid, prev.inputs[:, i]) for i in range(NU)])
        forces = np.interp(tk, prev.times, prev.forces)
        return states, inputs, forces

    def _solve(self, q, mode, u_now, along, knot_modes, t_now, realtime) -> LocalPlanResult:
        horizon = self.cfg.horizon_s
        lay = self.nlp.layout
        warm = self._warm_guess(q, t_now, horizon)
        t_guess = horizon if lay.free_time else None
        solver = self._solver(warm=warm is not None, realtime=realtime)
        retry = self._solver(warm=warm is not None, realtime=realtime, retry=True)
        best: LocalPlanResult | None = None
        best_lam: tuple = ()
        tried, iters, reasons = 0, 0, []
        target = along[-1]
        h = horizon / self.cfg.knots
        failed: list[np.ndarray] = []
        for schedule in self.schedules(q, mode, target, knot_modes, h, u_now):
            if best is not None and tried >= self.cfg.max_schedules:
                break
            tried += 1
            again = any(_same_schedule(schedule, f) for f in self._failed)
            solver_k = retry if again and warm is not None else solver
            guess = warm if warm is not None else self._guess(q, along, horizon, schedule, u_now)
            x0 = self._pack_guess(lay, guess, u_now, schedule, t_guess)
            lbx, ubx, lbg, ubg = self.schedule_bounds(schedule, float(q[4]))
            args = {
                "x0": x0,
                "p": self._parameters(q, u_now, along, schedule, horizon, guess[0]),
                "lbx": lbx,
                "ubx": ubx,
                "lbg": lbg,
                "ubg": ubg,
            }
            prev = self._prev
            if warm is not None and prev is not None and _same_schedule(schedule, prev.modes[:-1]):
                # The multipliers hold the previous plan's active set; under another mode
                # schedule they held IPOPT at its 30-iteration cap on 31 of 433 warm solves
                # of paper_doorway's side door, where the primal start alone needs 9-26.
                args["lam_g0"], args["lam_x0"] = prev.lam_g, prev.lam_x
            sol = solver_k(**args)
            stats = solver_k.stats()
            iters += int(stats.get("iter_count", 0))
            if not stats["success"]:
                reasons.append(str(stats["return_status"]))
                if reasons[-1] == OUT_OF_TIME:
                    break  # the deadline has passed: no time for other schedules
                failed.append(schedule)
                continue
            cost = float(sol["f"])
            if best is None or cost < best.cost:
                w = np.asarray(sol["x"]).ravel()
                t_sol = float(w[-1]) if lay.free_time else horizon
                states, inputs, forces, modes, times, slack = self._unpack(w, lay, schedule, t_sol)
                best = LocalPlanResult(
                    states, inputs, modes, forces, times, solver=self.name, cost=cost
                )
                best.details["obstacle_slack_m"] = slack
                best_lam = (np.asarray(sol["lam_g"]).ravel(), np.asarray(sol["lam_x"]).ravel())
        self._failed = failed
        if best is None:
            reason = "solver failed: " + ", ".join(reasons)
            result = LocalPlanResult.failed(self.name, reason, iters)
            result.details["out_of_time"] = OUT_OF_TIME in reasons
            return result
        best.iterations = iters
        best.details["schedules_tried"] = tried
        self._prev = _Previous(
            t_now or 0.0,
            best.times,
            best.states,
            best.inputs,
            best.forces,
            best.modes.astype(float),
            *best_lam,
        )
        return best

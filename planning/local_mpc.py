"""The hybrid taut/slack local MPC (DESIGN section 4; Xiao et al. ICRA 2021, section V-B), fast
formulation, and what both formulations share.

Over a horizon of N knots, minimise
    ||q_N - q_target||^2_Q + S_t t + sum_k (||u_k||^2_R + S_F F_k + S_l (l0 - l_k) + S_dF dF_k^2)
subject to q_0 = q_now, the hybrid dynamics of `core.model` (RK4 over `casadi_rates` with the
knot's mode s_k), the tension band F_MSE(q_k, u_k) -/+ sigma on taut knots and F_k = 0 on slack
ones, the guards (taut knots: l = l0, the robot not moving toward the person, F >= F_bar),
state and input bounds, and ||x - x_obs|| >= d + r + r_obs for robot and person against the
nearest map obstacles (`planning.obstacles`).

The two formulations differ only in how s_k is obtained and how the NLP is solved:
- fast (this module, the default): s_k is a *parameter*, a mode schedule enumerated per solve
  from the reference's modes, the previous plan and the guards; the NLP is smooth, built once
  in SX (`expand`), the horizon fixed by default (free final time is an option; both are
  measured by bench/local_planning), IPOPT with loose tolerances, a warm start from the
  previous solution shifted in time (primal and dual);
- paper (`planning.local_mpc_paper`): s_k = if_else(guards(q_k, u_k)) inside the NLP, free
  final time, IPOPT with its defaults, started from the reference.
Both return a publishable `LocalPlanResult`: on a failed, non-finite or late solve, or a start
in collision, it is the safe stop plan (status 1) with the reason.
"""

from __future__ import annotations

import hashlib
import math
import os
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from core.model import (
    SLACK,
    TAUT,
    ModelParams,
    Q,
    casadi_person,
    casadi_rates,
    casadi_tension,
    leash_speed,
    person_position,
    rk4,
    world_velocity,
)
from core.occupancy_map import OccupancyGrid
from core.se2 import wrap_angle
from planning.config import LocalMpcConfig, SafePlanConfig
from planning.obstacles import ObstacleSelector
from planning.safe_plan import STATUS_OK, LocalPlanResult, safe_stop_plan

NX, NU = 5, 3
NZ = NX + 1  # stage state z_k = (q_k, F_{k-1})
NW = NZ + NU + 1  # per stage: z_k, u_k, F_k
L_TOL = 1e-3  # taut knots keep l within this of l0 (the measured l is noisy) [m]
BIG = 1e3  # an "unbounded" force bound [N]
CACHE_DIR = Path(__file__).resolve().parents[1] / "build" / "mpc"  # compiled NLPs (jit)


def wrap_near(angle: float, ref: float) -> float:
    """`angle` shifted by a multiple of 2 pi to lie within pi of `ref`."""
    return ref + wrap_angle(angle - ref)


@dataclass
class _Nlp:
    solver: ca.Function
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    free_time: bool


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


def compiled_nlp(solver: ca.Function) -> Path:
    """The NLP's functions as C, compiled by gcc once and cached by the code's hash under
    build/mpc/ (~20 s the first time, then a load): evaluations ~2x faster than CasADi's
    virtual machine. The file is written under a temporary name and renamed, so that
    processes starting together never load a half-written library."""
    CACHE_DIR.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=CACHE_DIR) as tmp:
        # CasADi writes generated code to the working directory only: a unique name there.
        name = f"local_mpc_{os.getpid()}_{Path(tmp).name}.c"
        solver.generate_dependencies(name, {"with_header": False})
        source = Path(tmp) / "local_mpc.c"
        shutil.move(name, source)
        code = source.read_text().replace(name[:-2], "local_mpc")  # the name is in the code
        source.write_text(code)
        digest = hashlib.sha1(code.encode()).hexdigest()[:16]
        library = CACHE_DIR / f"local_mpc_{digest}.so"
        if not library.exists():
            built = Path(tmp) / library.name
            subprocess.run(
                ["gcc", "-fPIC", "-shared", "-O1", str(source), "-o", str(built), "-lm"],
                check=True,
                capture_output=True,
            )
            os.replace(built, library)
    return library


def build_nlp(
    params: ModelParams,
    cfg: LocalMpcConfig,
    *,
    guard_modes: bool,
    free_time: bool,
    solver_options: dict,
) -> _Nlp:
    """The NLP of DESIGN section 4 with stage-wise variables w = [z_k, u_k, F_k]_k, z_N[, t],
    z_k = (q_k, F_{k-1}): carrying the previous tension in the stage state keeps the S_dF term
    stage-local (a structure-exploiting solver needs stage-separable costs).

    Parameters: q0 (5), q_target (5), schedule s (N; ignored when `guard_modes`), robot and
    person obstacle circles (K x 3 each), the fixed horizon (1)."""
    n, k_obs, w_ = cfg.knots, cfg.obstacles.count, cfg.weights
    f_rates, f_tension = casadi_rates(params), casadi_tension(params)
    f_person = casadi_person(params)
    l0 = params.leash_length
    p_q0, p_target = ca.SX.sym("q0", NX), ca.SX.sym("q_target", NX)
    p_s = ca.SX.sym("s", n)
    p_obs_r, p_obs_h = ca.SX.sym("obs_r", 3, k_obs), ca.SX.sym("obs_h", 3, k_obs)
    p_t = ca.SX.sym("t_fixed")
    params_vec = ca.vertcat(p_q0, p_target, p_s, ca.vec(p_obs_r), ca.vec(p_obs_h), p_t)

    zs = [ca.SX.sym(f"z{k}", NZ) for k in range(n + 1)]
    us = [ca.SX.sym(f"u{k}", NU) for k in range(n)]
    fs = [ca.SX.sym(f"F{k}") for k in range(n)]
    t_var = ca.SX.sym("t") if free_time else None
    horizon = t_var if free_time else p_t
    h = horizon / n

    def shoot(q: ca.SX, u: ca.SX, s: ca.SX) -> ca.SX:
        return rk4(lambda x: f_rates(x, u, s), q, h)

    def obstacle_rows(q: ca.SX) -> list[ca.SX]:
        xh = f_person(q)
        rows = []
        for obs, pos, radius in (
            (p_obs_r, q[:2], params.robot_radius),
            (p_obs_h, xh, params.person_radius),
        ):
            for j in range(k_obs):
                need = cfg.obstacles.margin + radius + obs[2, j]
                rows.append(ca.sumsqr(pos - obs[:2, j]) - need**2)
        return rows

    # Stage-wise order (gap z_{k+1} - F(z_k, u_k) first, then stage k's own constraints), the
    # layout structure-exploiting solvers need; fatrop was measured ~1.8x faster per solve
    # but hung in its restoration phase on an infeasible schedule, so IPOPT (wall-time
    # limited) solves both formulations.
    g: list[ca.SX] = []
    lbg: list[float] = []
    ubg: list[float] = []

    def add(rows: list[ca.SX] | ca.SX, lo: float, hi: float) -> None:
        for r in [rows] if isinstance(rows, ca.SX) else rows:
            g.append(r)
            lbg.extend([lo] * r.numel())
            ubg.extend([hi] * r.numel())

    cost = 0.0
    r_input = ca.diag(ca.DM(w_.r_input))
    speed = params.max_speed
    for k in range(n):
        z, u, f = zs[k], us[k], fs[k]
        q = z[:NX]
        f_mse = f_tension(q, u)
        v_along = leash_speed(Q(*ca.vertsplit(q)), *world_velocity(q[2], u[0], u[1]))
        if guard_modes:
            # The paper's mode logic: taut iff the leash is at full length, the robot is not
            # moving toward the person and the modelled tension reaches F_bar.
            taut = ca.logic_and(
                ca.logic_and(q[4] >= l0 - L_TOL, v_along >= 0), f_mse >= params.f_bar
            )
            s = ca.if_else(taut, 1.0, 0.0)
        else:
            s = p_s[k]
        add(zs[k + 1] - ca.vertcat(shoot(q, u, s), f), 0.0, 0.0)
        if k == 0:
            add(z - ca.vertcat(p_q0, 0.0), 0.0, 0.0)
        if guard_modes:
            # Tension band on taut knots, no tension on slack ones, l = l0 when taut.
            add([f - s * (f_mse - params.sigma), s * (f_mse + params.sigma) - f], 0.0, ca.inf)
            add(q[4] - s * (l0 - L_TOL) - (1 - s) * params.min_leash, 0.0, ca.inf)
        else:
            # Rows whose bounds the schedule sets per solve (`schedule_bounds`): the tension
            # band and the taut guard v . e_l >= 0; no zero rows, so the NLP stays regular.
            add([f - f_mse, v_along], -ca.inf, ca.inf)
        add(u[0] ** 2 + u[1] ** 2, 0.0, speed**2)
        if k > 0:
            add(obstacle_rows(q), 0.0, ca.inf)
            cost += w_.s_dforce * (f - z[NX]) ** 2
        cost += ca.bilin(r_input, u, u) + w_.s_force * f + w_.s_slack * (l0 - q[4])
    add(obstacle_rows(zs[n][:NX]), 0.0, ca.inf)
    err = zs[n][:NX] - p_target
    cost += ca.bilin(ca.diag(ca.DM(w_.q_terminal)), err, err) + w_.s_time * horizon

    w_list = []
    for k in range(n):
        w_list += [zs[k], us[k], fs[k]]
    w_list.append(zs[n])
    if free_time:
        w_list.append(t_var)
    nlp = {"x": ca.vertcat(*w_list), "p": params_vec, "f": cost, "g": ca.vertcat(*g)}
    nlp_solver = ca.nlpsol("local_mpc", "ipopt", nlp, solver_options)
    if cfg.jit:
        library = compiled_nlp(nlp_solver)
        options = {k: v for k, v in solver_options.items() if k != "expand"}
        nlp_solver = ca.nlpsol("local_mpc", "ipopt", str(library), options)

    z_lo = [-ca.inf, -ca.inf, -ca.inf, -ca.inf, params.min_leash, -ca.inf]
    z_hi = [ca.inf, ca.inf, ca.inf, ca.inf, l0, ca.inf]
    u_lo = [-speed, -params.max_lateral_speed, -params.max_yaw_rate, 0.0]
    u_hi = [speed, params.max_lateral_speed, params.max_yaw_rate, BIG]
    lbx, ubx = [], []
    for k in range(n):
        # z_0 is pinned by its equality; bounds on it would make a noisy start infeasible.
        lbx += ([-ca.inf] * NZ if k == 0 else z_lo) + u_lo
        ubx += ([ca.inf] * NZ if k == 0 else z_hi) + u_hi
    lbx += z_lo
    ubx += z_hi
    if free_time:
        lbx.append(cfg.min_horizon_s)
        ubx.append(cfg.max_horizon_s)
    return _Nlp(
        nlp_solver,
        np.array(lbx),
        np.array(ubx),
        np.array(lbg, float),
        np.array(ubg, float),
        free_time,
    )


class MpcBase:
    """Target choice, obstacle selection, checks and packaging shared by both formulations."""

    name = "mpc"

    def __init__(self, params: ModelParams, cfg: LocalMpcConfig, safe: SafePlanConfig) -> None:
        self.params = params
        self.cfg = cfg
        self.safe = safe
        self._selector: ObstacleSelector | None = None
        self._prev: _Previous | None = None
        self._ref_key: int | None = None
        self._ref_index = 0

    # --- interface -----------------------------------------------------------------------
    def reset(self) -> None:
        """Forget the warm start and the progress along the reference."""
        self._prev = None
        self._ref_key = None
        self._ref_index = 0

    def solve(
        self,
        q_now: np.ndarray,
        mode_now: int,
        reference: np.ndarray,
        ref_modes: np.ndarray,
        grid: OccupancyGrid,
        *,
        t_now: float | None = None,
    ) -> LocalPlanResult:
        """A plan from q_now toward the (M, 5) `reference` (with (M,) modes); `t_now` [s] is
        the state's time, used to shift the warm start. Always returns a publishable plan."""
        start = time.perf_counter()
        q = np.asarray(q_now, dtype=float).copy()
        u_now = self._input_now(t_now)
        if not np.isfinite(q).all() or mode_now not in (SLACK, TAUT):
            return self._fail(q, mode_now, u_now, "non-finite state or bad mode", start)
        ref = np.asarray(reference, dtype=float)
        if ref.ndim != 2 or ref.shape[1] != NX or len(ref) == 0 or not np.isfinite(ref).all():
            return self._fail(q, mode_now, u_now, "bad reference", start)
        if mode_now == TAUT:
            q[4] = self.params.leash_length  # taut means l = l0; the measurement is noisy
        q[4] = min(q[4], self.params.leash_length)
        if self._selector is None or self._selector.grid is not grid:
            self._selector = ObstacleSelector(grid, self.cfg.obstacles)
            self._prev = None
        if (reason := self._start_collision(q, grid)) is not None:
            return self._fail(q, mode_now, u_now, reason, start)
        target, knot_modes, along = self._target(q, ref, np.asarray(ref_modes, dtype=int))
        result = self._solve(q, int(mode_now), target, knot_modes, along, t_now)
        result.solve_time_ms = (time.perf_counter() - start) * 1e3
        if result.status == STATUS_OK and not result.is_finite():
            result.status, result.reason = 1, "non-finite solution"
        if result.status != STATUS_OK:
            self._prev = None
            return self._fail(q, mode_now, u_now, result.reason, start, result)
        if result.solve_time_ms > 1e3 * self.deadline_s:
            # Too late to publish, but a valid solution: it still warm-starts the next solve.
            reason = f"late solve ({result.solve_time_ms:.0f} ms)"
            return self._fail(q, mode_now, u_now, reason, start, result)
        return result

    def _fail(
        self,
        q: np.ndarray,
        mode: int,
        u_now: np.ndarray,
        reason: str,
        start: float,
        failed: LocalPlanResult | None = None,
    ) -> LocalPlanResult:
        """The safe stop plan in place of a plan that cannot be trusted."""
        mode = mode if mode in (SLACK, TAUT) else TAUT
        plan = safe_stop_plan(q, mode, u_now, self.params, self.safe, reason)
        plan.solver = f"{self.name}/safe_stop"
        if failed is not None:
            plan.iterations = failed.iterations
        plan.solve_time_ms = (time.perf_counter() - start) * 1e3
        return plan

    # --- for subclasses ------------------------------------------------------------------
    deadline_s = 0.1

    def _solve(
        self,
        q: np.ndarray,
        mode: int,
        target: np.ndarray,
        knot_modes: np.ndarray,
        along: np.ndarray,
        t_now: float | None,
    ) -> LocalPlanResult:
        raise NotImplementedError

    def _parameters(
        self,
        q: np.ndarray,
        target: np.ndarray,
        schedule: np.ndarray,
        horizon: float,
        guess: np.ndarray,
    ) -> np.ndarray:
        """The parameter vector; obstacles are picked near the guessed robot/person paths."""
        states = self._unpack(guess, schedule, horizon)[0]
        person = np.column_stack(person_position(Q(*states.T)))
        assert self._selector is not None
        obs_r = self._selector.select(np.vstack([states[:, :2], target[None, :2]]))
        obs_h = self._selector.select(person)
        return np.concatenate(
            [q, target, schedule, obs_r.T.ravel(order="F"), obs_h.T.ravel(order="F"), [horizon]]
        )

    def _unpack(self, w: np.ndarray, schedule: np.ndarray, horizon: float) -> tuple:
        n = self.cfg.knots
        stages = w[: n * NW].reshape(n, NW)
        states = np.vstack([stages[:, :NX], w[n * NW : n * NW + NX]])
        inputs = stages[:, NZ : NZ + NU]
        forces = np.append(stages[:, -1], stages[-1, -1])
        modes = np.append(schedule, schedule[-1]).astype(np.int8)
        times = np.linspace(0.0, horizon, n + 1)
        return states, inputs, forces, modes, times

    def _pack_guess(
        self, states: np.ndarray, inputs: np.ndarray, forces: np.ndarray, horizon: float | None
    ) -> np.ndarray:
        n = self.cfg.knots
        f_prev = np.concatenate([[0.0], forces[: n - 1]])
        stages = np.column_stack([states[:n], f_prev, inputs, forces[:n]])
        parts = [stages.ravel(), states[n], forces[n - 1 : n]]
        if horizon is not None:
            parts.append([horizon])
        return np.concatenate(parts)

    def _guess(
        self, q: np.ndarray, along: np.ndarray, horizon: float, schedule: np.ndarray
    ) -> tuple:
        """A cold start: the reference's states at the knots, the body-frame inputs that drive
        them and the model's tension for those, close to dynamically feasible. While the
        leading knots are slack the person stands still, so (phi, l) follow from the geometry."""
        n, p = self.cfg.knots, self.params
        states = along.copy()
        states[1:][schedule > 0.5, 4] = p.leash_length  # knot k+1 ends interval k
        slack_lead = int(np.argmax(schedule > 0.5)) if np.any(schedule > 0.5) else n
        if slack_lead > 0:
            psi0 = q[2] - q[3]
            person = q[:2] - q[4] * np.array([math.cos(psi0), math.sin(psi0)])
            d = states[1 : slack_lead + 1, :2] - person
            dist = np.maximum(np.linalg.norm(d, axis=1), p.min_leash)
            states[1 : slack_lead + 1, 4] = np.minimum(dist, p.leash_length)
            psi = np.unwrap(np.concatenate([[psi0], np.arctan2(d[:, 1], d[:, 0])]))[1:]
            states[1 : slack_lead + 1, 3] = states[1 : slack_lead + 1, 2] - psi
        vw = np.diff(states[:, :2], axis=0) / (horizon / n) / p.alpha[0]
        th = states[:-1, 2]
        c, s = np.cos(th), np.sin(th)
        inputs = np.column_stack(
            [c * vw[:, 0] + s * vw[:, 1], -s * vw[:, 0] + c * vw[:, 1], np.diff(states[:, 2])]
        )
        inputs[:, 2] /= (horizon / n) * p.alpha[2]
        inputs = np.clip(
            inputs,
            [-p.max_speed, -p.max_lateral_speed, -p.max_yaw_rate],
            [p.max_speed, p.max_lateral_speed, p.max_yaw_rate],
        )
        psi = states[:-1, 2] - states[:-1, 3]
        along = p.alpha[0] * (vw[:, 0] * np.cos(psi) + vw[:, 1] * np.sin(psi))
        forces = np.maximum(p.beta1 * along + p.beta2, p.f_bar) * (schedule > 0.5)
        return states, inputs, np.append(forces, forces[-1])

    # --- shared steps --------------------------------------------------------------------
    def _input_now(self, t_now: float | None) -> np.ndarray:
        """What the robot executes now: the last plan's input at this time (zeros if none)."""
        if self._prev is None:
            return np.zeros(NU)
        elapsed = 0.0 if t_now is None else t_now - self._prev.t
        k = int(np.searchsorted(self._prev.times, elapsed, side="right")) - 1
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

    def _target(self, q: np.ndarray, ref: np.ndarray, ref_modes: np.ndarray) -> tuple:
        """q_target a lookahead ahead of the robot's nearest reference point (the path's end
        near the goal), the reference's mode at each knot's share of that lookahead, and the
        reference's states there (q_now first), the cold start's path."""
        seg = np.linalg.norm(np.diff(ref[:, :2], axis=0), axis=1)
        arc = np.concatenate([[0.0], np.cumsum(seg)])
        # Progress is searched near the last match, so that a path passing the same place
        # twice (a slack repositioning) is followed in order; a new reference is searched whole.
        lo, hi = max(self._ref_index - 5, 0), min(self._ref_index + 80, len(ref))
        if id(ref) != self._ref_key:
            self._ref_key, lo, hi = id(ref), 0, len(ref)
        i0 = lo + int(np.argmin(np.linalg.norm(ref[lo:hi, :2] - q[:2], axis=1)))
        self._ref_index = i0
        ahead = self.cfg.lookahead_speed * self.cfg.horizon_s
        n = self.cfg.knots
        idx = np.searchsorted(arc, arc[i0] + ahead * np.arange(1, n + 1) / n).clip(0, len(ref) - 1)
        # The reference interpolated by arc length (angles unwrapped along it, then shifted
        # within pi of q_now), so that the knots advance evenly.
        unwrapped = ref.copy()
        unwrapped[:, 2:4] = np.unwrap(ref[:, 2:4], axis=0)
        s_k = arc[i0] + ahead * np.arange(1, n + 1) / n
        ahead_q = np.column_stack([np.interp(s_k, arc, unwrapped[:, i]) for i in range(NX)])
        for i in (2, 3):
            ahead_q[:, i] += wrap_near(ahead_q[0, i], q[i]) - ahead_q[0, i]
        along = np.vstack([q, ahead_q])
        modes = ref_modes[idx] if len(ref_modes) == len(ref) else np.full(n, TAUT)
        return along[-1].copy(), modes.astype(float), along


def fast_solver_options(cfg: LocalMpcConfig, *, warm: bool) -> dict:
    """IPOPT options measured fastest on bench/local_planning: loose tolerances suffice (a plan
    is replaced 0.1 s later); a warm start begins with a small barrier parameter."""
    opts: dict = {
        "expand": True,
        "print_time": False,
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "ipopt.max_iter": cfg.max_iterations if warm else cfg.cold_max_iterations,
        "ipopt.tol": 1e-4,
        "ipopt.acceptable_tol": 1e-2,
        "ipopt.acceptable_iter": 2,
        "ipopt.max_wall_time": cfg.deadline_s if warm else cfg.cold_deadline_s,
    }
    if warm:
        opts.update(
            {
                "ipopt.warm_start_init_point": "yes",
                "ipopt.mu_init": 1e-3,
                "ipopt.warm_start_bound_push": 1e-6,
                "ipopt.warm_start_mult_bound_push": 1e-6,
            }
        )
    return opts


class FastLocalPlanner(MpcBase):
    """Fixed mode schedules (enumerated, guard-consistent) as parameters and bounds, expand,
    IPOPT warm-started from the previous solution shifted in time."""

    name = "ipopt-schedule"

    def __init__(self, params: ModelParams, cfg: LocalMpcConfig, safe: SafePlanConfig) -> None:
        super().__init__(params, cfg, safe)
        self.deadline_s = cfg.deadline_s
        self.nlp, self.nlp_warm = (
            build_nlp(
                params,
                cfg,
                guard_modes=False,
                free_time=cfg.free_final_time,
                solver_options=fast_solver_options(cfg, warm=warm),
            )
            for warm in (False, True)
        )
        self._rows = self._schedule_rows()

    def _schedule_rows(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Indices of the per-knot schedule rows in g (band, guard) and of l_k, F_k in w."""
        n, k_obs = self.cfg.knots, self.cfg.obstacles.count
        band, guard, row = [], [], 0
        for k in range(n):
            row += NZ + (NZ if k == 0 else 0)
            band.append(row)
            guard.append(row + 1)
            row += 2 + 1 + (2 * k_obs if k > 0 else 0)
        l_idx = np.array([k * NW + 4 for k in range(1, n)] + [n * NW + 4])
        f_idx = np.array([k * NW + NZ + NU for k in range(n)])
        return np.array(band), np.array(guard), l_idx, f_idx

    def schedule_bounds(self, schedule: np.ndarray, nlp: _Nlp) -> tuple:
        """(lbx, ubx, lbg, ubg) for a mode schedule: taut knots get l = l0, the tension band
        F_MSE -/+ sigma, F >= F_bar and v . e_l >= 0; slack knots F = 0 and l <= l0."""
        p, taut = self.params, schedule.astype(bool)
        band, guard, l_idx, f_idx = self._rows
        lbx, ubx, lbg, ubg = nlp.lbx.copy(), nlp.ubx.copy(), nlp.lbg.copy(), nlp.ubg.copy()
        lbg[band] = np.where(taut, -p.sigma, -np.inf)
        ubg[band] = np.where(taut, p.sigma, np.inf)
        lbg[guard] = np.where(taut, 0.0, -np.inf)
        lbx[f_idx] = np.where(taut, p.f_bar, 0.0)
        ubx[f_idx] = np.where(taut, BIG, 0.0)
        # l_k for k = 1..N follows the mode of the interval ending there.
        lbx[l_idx] = np.where(taut, p.leash_length - L_TOL, p.min_leash)
        return lbx, ubx, lbg, ubg

    def schedules(
        self, q: np.ndarray, mode: int, target: np.ndarray, knot_modes: np.ndarray, h: float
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
            reach = min(math.ceil(gap / (self.params.max_speed * h)) + 1, n)

        def fix(s: np.ndarray) -> np.ndarray:
            s = s.astype(float)
            s[:reach] = SLACK
            return s

        l0 = self.params.leash_length
        person = np.array(person_position(Q(*q)))
        toward = np.linalg.norm(target[:2] - person) < l0 - L_TOL
        cands = [np.full(n, float(SLACK))] if toward else []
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

    def _solve(self, q, mode, target, knot_modes, along, t_now) -> LocalPlanResult:
        horizon = self.cfg.horizon_s
        warm = self._warm_guess(q, t_now, horizon)
        t_guess = horizon if self.nlp.free_time else None
        nlp = self.nlp_warm if warm is not None else self.nlp
        best: LocalPlanResult | None = None
        best_lam: tuple = ()
        tried, iters, reasons = 0, 0, []
        for schedule in self.schedules(q, mode, target, knot_modes, horizon / self.cfg.knots):
            if best is not None and tried >= self.cfg.max_schedules:
                break
            tried += 1
            guess = warm if warm is not None else self._guess(q, along, horizon, schedule)
            x0 = self._pack_guess(*guess, t_guess)
            lbx, ubx, lbg, ubg = self.schedule_bounds(schedule, nlp)
            args = {
                "x0": x0,
                "p": self._parameters(q, target, schedule, horizon, x0),
                "lbx": lbx,
                "ubx": ubx,
                "lbg": lbg,
                "ubg": ubg,
            }
            if warm is not None and self._prev is not None:
                args["lam_g0"], args["lam_x0"] = self._prev.lam_g, self._prev.lam_x
            sol = nlp.solver(**args)
            stats = nlp.solver.stats()
            iters += int(stats.get("iter_count", 0))
            if not stats["success"]:
                reasons.append(stats["return_status"])
                continue
            cost = float(sol["f"])
            if best is None or cost < best.cost:
                w = np.asarray(sol["x"]).ravel()
                t_sol = float(w[-1]) if nlp.free_time else horizon
                states, inputs, forces, modes, times = self._unpack(w, schedule, t_sol)
                best = LocalPlanResult(
                    states, inputs, modes, forces, times, solver=self.name, cost=cost
                )
                best_lam = (np.asarray(sol["lam_g"]).ravel(), np.asarray(sol["lam_x"]).ravel())
        if best is None:
            reason = "solver failed: " + ", ".join(reasons)
            return LocalPlanResult.failed(self.name, reason, iters)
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

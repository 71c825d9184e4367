"""The paper-faithful local MPC (Xiao et al. ICRA 2021, section V-B; DESIGN section 4), kept as
the baseline the fast formulation (`planning.local_mpc`) is measured against.

As the paper describes it: one NLP over the horizon with the mode decided inside it by
if-else logic on the guards (s_k = 1 iff l_k = l0, v . e_l >= 0 and F_MSE >= F_bar), free final
time t in the cost, multiple shooting of the hybrid model, IPOPT with its default tolerances,
started afresh from the reference at every solve (no warm start). The cost,
constraints, obstacle circles and the fail-safe packaging are shared with the fast one.
"""

from __future__ import annotations

import numpy as np

from core.model import ModelParams, Q, U, leash_speed, tension_model, world_velocity
from planning.config import LocalMpcConfig, SafePlanConfig
from planning.local_mpc import L_TOL, MpcBase, build_nlp
from planning.safe_plan import LocalPlanResult


class PaperLocalPlanner(MpcBase):
    """If-else mode logic inside the NLP, free final time, IPOPT defaults, cold start."""

    name = "ipopt-ifelse"

    def __init__(self, params: ModelParams, cfg: LocalMpcConfig, safe: SafePlanConfig) -> None:
        super().__init__(params, cfg, safe)
        self.deadline_s = cfg.paper_deadline_s
        opts = {
            "expand": True,
            "print_time": False,
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "ipopt.max_iter": cfg.paper_max_iterations,
            "ipopt.max_wall_time": cfg.paper_deadline_s,
        }
        self.nlp = build_nlp(params, cfg, guard_modes=True, free_time=True, solver_options=opts)

    def guard_modes(self, states: np.ndarray, inputs: np.ndarray) -> np.ndarray:
        """The modes the NLP's if-else logic chose, re-evaluated at the solution's knots."""
        p = self.params
        modes = np.zeros(len(states), dtype=np.int8)
        for k, (q, u) in enumerate(zip(states[:-1], inputs, strict=True)):
            qs, us = Q(*q), U(*u)
            v_along = float(leash_speed(qs, *world_velocity(qs.theta, us.vx, us.vy)))
            f_mse = float(tension_model(qs, us, p))
            modes[k] = int(q[4] >= p.leash_length - L_TOL and v_along >= 0 and f_mse >= p.f_bar)
        modes[-1] = modes[-2]
        return modes

    def _solve(self, q, mode, target, knot_modes, along, t_now) -> LocalPlanResult:
        del mode, knot_modes, t_now  # the NLP decides the modes itself and starts cold
        horizon = self.cfg.horizon_s
        schedule = np.ones(self.cfg.knots)  # the guess's modes; the NLP ignores the parameter
        x0 = self._pack_guess(*self._guess(q, along, horizon, schedule), horizon)
        nlp = self.nlp
        sol = nlp.solver(
            x0=x0,
            p=self._parameters(q, target, schedule, horizon, x0),
            lbx=nlp.lbx,
            ubx=nlp.ubx,
            lbg=nlp.lbg,
            ubg=nlp.ubg,
        )
        stats = nlp.solver.stats()
        iters = int(stats.get("iter_count", 0))
        if not stats["success"]:
            reason = f"solver failed: {stats['return_status']}"
            return LocalPlanResult.failed(self.name, reason, iters)
        w = np.asarray(sol["x"]).ravel()
        states, inputs, forces, _, times = self._unpack(w, schedule, float(w[-1]))
        modes = self.guard_modes(states, inputs)
        return LocalPlanResult(
            states,
            inputs,
            modes,
            forces,
            times,
            solver=self.name,
            cost=float(sol["f"]),
            iterations=iters,
        )

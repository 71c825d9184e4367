"""The paper-faithful local MPC (Xiao et al. ICRA 2021, section V-B; architecture §4), kept as
the baseline the fast formulation (`planning.local_mpc`) is measured against.

As the paper poses it: one mixed-integer program over the horizon, the mode s_k of each knot
a binary variable whose guards are constraints (taut knots: l = l0, v . e_l >= 0, the
tension band F_MSE -/+ sigma and F >= F_bar; slack knots: F = 0), free final time t in the
cost, multiple shooting of the hybrid model, started afresh from the reference at every solve
(no warm start). It is solved by bonmin's NLP branch and bound (B-BB, IPOPT at the nodes),
which CasADi ships. An earlier version hid the modes inside IPOPT as if-else guards; that
program is not smooth and IPOPT finished 1 solve in 36 on a guided run's states, which made
the comparison meaningless. The cost, constraints, obstacles, input-rate bounds and the
fail-safe packaging are shared with the fast formulation.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
from collections.abc import Iterator
from dataclasses import replace

import numpy as np

from planning.config import LocalMpcConfig
from planning.local_mpc import MpcBase, Nlp, build_nlp
from planning.safe_plan import LocalPlanResult


def bonmin_options(cfg: LocalMpcConfig, *, realtime: bool) -> dict:
    """B-BB with iteration and node budgets; a wall-clock limit only in real time."""
    opts: dict = {
        "bonmin.algorithm": "B-BB",
        "bonmin.node_limit": cfg.paper_node_limit,
        "bonmin.max_iter": cfg.paper_max_iterations,
    }
    if realtime:
        opts["bonmin.time_limit"] = cfg.paper_deadline_s
    return opts


LIBC = ctypes.CDLL(None)


@contextlib.contextmanager
def native_stdout_silenced() -> Iterator[None]:
    """Bonmin's branch-and-bound log (NLP0012I ...) goes to the C stdout whatever its
    *_log_level options say (CasADi 3.8.2, measured): file descriptor 1 is pointed at
    /dev/null for the solve."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 1)
            yield
    finally:
        LIBC.fflush(None)  # what the C library still buffers goes to /dev/null too
        os.dup2(saved, 1)
        os.close(saved)


QUIET_BONMIN = {
    "expand": True,
    "print_time": False,
    "bonmin.print_level": 0,
    "bonmin.bb_log_level": 0,
    "bonmin.nlp_log_level": 0,
    "bonmin.nlp_log_at_root": 0,
    "bonmin.sb": "yes",
}


class PaperLocalPlanner(MpcBase):
    """Integer mode variables (bonmin B-BB), free final time, cold start from the reference."""

    name = "bonmin-minlp"

    @staticmethod
    def _own_config(cfg: LocalMpcConfig) -> LocalMpcConfig:
        """The paper's clearance: the margin d alone, the same at every knot, against the
        shared circles only (the baseline as it was measured)."""
        obstacles = replace(cfg.obstacles, person_growth=0.0, knot_nearest=False)
        return replace(cfg, obstacles=obstacles)

    @property
    def deadline_s(self) -> float:
        return self.cfg.paper_deadline_s

    def _build_nlp(self) -> Nlp:
        return build_nlp(
            self.params,
            self.cfg,
            self.control,
            integer_modes=True,
            free_time=True,
            plugin="bonmin",
            base_options=QUIET_BONMIN,
        )

    def _solve(self, q, mode, u_now, along, knot_modes, t_now, realtime) -> LocalPlanResult:
        del mode, t_now  # the program decides the modes itself and starts cold
        horizon = self.cfg.horizon_s
        lay = self.nlp.layout
        # The start's modes: the global plan's, or slack when the target lies toward the
        # person (the guards allow nothing else; a taut start left bonmin's root infeasible).
        schedule = np.zeros_like(knot_modes) if self._toward_person(q, along[-1]) else knot_modes
        guess = self._guess(q, along, horizon, schedule, u_now)
        x0 = self._pack_guess(lay, guess, u_now, schedule, horizon)
        solver = self.nlp.solver(bonmin_options(self.cfg, realtime=realtime))
        nlp = self.nlp
        with native_stdout_silenced():
            sol = solver(
                x0=x0,
                p=self._parameters(q, u_now, along, schedule, horizon, guess[0]),
                lbx=nlp.lbx,
                ubx=nlp.ubx,
                lbg=nlp.lbg,
                ubg=nlp.ubg,
            )
        stats = solver.stats()
        iters = int(stats.get("iter_count", 0))
        if not stats["success"]:
            reason = f"solver failed: {stats['return_status']}"
            return LocalPlanResult.failed(self.name, reason, iters)
        w = np.asarray(sol["x"]).ravel()
        states, inputs, forces, modes, times, slack = self._unpack(w, lay, schedule, float(w[-1]))
        plan = LocalPlanResult(
            states,
            inputs,
            modes,
            forces,
            times,
            solver=self.name,
            cost=float(sol["f"]),
            iterations=iters,
        )
        plan.details["obstacle_slack_m"] = slack
        return plan

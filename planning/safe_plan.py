"""The local plan type shared by both MPC formulations, and the decelerate-to-stop plan
published whenever no trustworthy MPC plan exists (failed, non-finite or late solve, stale or
invalid state, no map, no goal): the robot leads a blind person, so every failure ends in a
controlled stop, never in a repeated last command (common brief, "Safety first").

The stop ramps the commanded body velocity down to zero at the configured deceleration,
starting from the input the robot is executing now (the previous plan's), so control never
sees a jump; the states are the hybrid model's prediction of that ramp (domain.model.step).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from domain.knots import knot_at
from domain.model import SLACK, TAUT, ModelParams, step
from lcmtypes.local_plan_lcmt import local_plan_lcmt
from planning.config import SafePlanConfig

# local_plan_lcmt.status, defined once in the message type.
STATUS_OK = local_plan_lcmt.OK
STATUS_SAFE_STOP = local_plan_lcmt.SAFE_STOP
STATUS_GOAL_REACHED = local_plan_lcmt.GOAL_REACHED
STATUS_NO_PATH = local_plan_lcmt.NO_PATH
STATUS_UNREACHABLE = local_plan_lcmt.UNREACHABLE
#: The name of each status, as planning's heartbeat counts it and the terminal shows it.
STATUS_NAMES = {
    STATUS_OK: "ok",
    STATUS_SAFE_STOP: "safe_stop",
    STATUS_GOAL_REACHED: "goal_reached",
    STATUS_NO_PATH: "no_path",
    STATUS_UNREACHABLE: "unreachable",
}


#: `LocalPlanResult.solver` of a stop the planning node published without running a solver (no
#: state yet, stale data, no map or goal); a planner's own stop is "<planner>/safe_stop".
NO_SOLVE = "safe_stop"


def status_name(status: int) -> str:
    """The name of a `local_plan_lcmt.status`; an unknown code (a newer peer's) is named by its
    number instead of failing."""
    return STATUS_NAMES.get(status, f"status_{status}")


@dataclass
class LocalPlanResult:
    """Knots k = 0..N at `times` [s, relative]; input k holds on [t_k, t_{k+1})."""

    states: np.ndarray  # (N+1, 5) q = (x, y, theta, phi, l)
    inputs: np.ndarray  # (N, 3) u = (vx, vy, omega)
    modes: np.ndarray  # (N+1,) 0 slack / 1 taut
    forces: np.ndarray  # (N+1,) planned tension [N]
    times: np.ndarray  # (N+1,) [s]
    status: int = STATUS_OK
    reason: str = ""
    solver: str = ""
    solve_time_ms: float = 0.0
    iterations: int = 0
    cost: float = 0.0
    details: dict = field(default_factory=dict)

    def input_at(self, t: float) -> np.ndarray:
        """The input held at time t [s] after the plan's start (zeros after its end)."""
        if len(self.inputs) == 0 or t >= self.times[-1] or not np.isfinite(t):
            return np.zeros(3)
        k = knot_at(self.times, t)
        return self.inputs[max(k, 0)].copy()

    @classmethod
    def failed(cls, solver: str, reason: str, iterations: int) -> LocalPlanResult:
        """An empty result saying why a solve failed (replaced by a safe plan before use)."""
        e = np.zeros(0)
        return cls(e, e, e, e, e, STATUS_SAFE_STOP, reason, solver, iterations=iterations)

    def is_finite(self) -> bool:
        arrays = (self.states, self.inputs, self.forces, self.times)
        return all(np.isfinite(a).all() for a in arrays) and np.isfinite(self.cost)


def ramp_down(u_now: np.ndarray, cfg: SafePlanConfig) -> np.ndarray:
    """(K, 3) inputs decelerating from u_now to rest: translation at `decel`, yaw at
    `yaw_decel`, the translation direction kept (so the robot does not swerve while stopping)."""
    n = max(int(np.ceil(cfg.duration_s / cfg.dt)), 1)
    u = np.nan_to_num(np.asarray(u_now, dtype=float), nan=0.0, posinf=0.0, neginf=0.0)
    t = np.arange(n) * cfg.dt
    speed = float(np.hypot(u[0], u[1]))
    scale = np.clip(1.0 - cfg.decel * t / speed, 0.0, 1.0) if speed > 1e-9 else np.zeros(n)
    yaw = np.sign(u[2]) * np.clip(abs(u[2]) - cfg.yaw_decel * t, 0.0, None)
    return np.column_stack([u[0] * scale, u[1] * scale, yaw])


def safe_stop_plan(
    q_now: np.ndarray | None,
    mode_now: int,
    u_now: np.ndarray | None,
    params: ModelParams,
    cfg: SafePlanConfig,
    reason: str,
    *,
    status: int = STATUS_SAFE_STOP,
) -> LocalPlanResult:
    """A decelerate-to-stop plan from q_now (status 1 with `reason`). A missing or non-finite
    state still gets the stop inputs; its states are then zeros, which no one may steer by."""
    inputs = ramp_down(np.zeros(3) if u_now is None else u_now, cfg)
    n = len(inputs)
    times = np.arange(n + 1) * cfg.dt
    states = np.zeros((n + 1, 5))
    modes = np.full(n + 1, mode_now if mode_now in (SLACK, TAUT) else TAUT, dtype=np.int8)
    forces = np.zeros(n + 1)
    q = None if q_now is None else np.asarray(q_now, dtype=float)
    if q is not None and np.isfinite(q).all():
        states[0] = q
        mode = int(modes[0])
        for k in range(n):
            states[k + 1], mode, forces[k] = step(states[k], inputs[k], mode, cfg.dt, params)
            modes[k + 1] = mode
        forces[n] = forces[n - 1]
    return LocalPlanResult(
        states, inputs, modes, forces, times, status=status, reason=reason, solver=NO_SOLVE
    )

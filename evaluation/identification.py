"""Identification of the hybrid model's parameters from a recorded run (the paper's section V-A,
architecture §3): the discount coefficients alpha = (alpha_x, alpha_y, alpha_theta, alpha_phi)
and the tension model F = beta1 (v . e_l) + beta2 with its band sigma.

Data: `sim_ground_truth` (or motion capture, as in the paper) gives q = (x, y, theta, phi, l)
at 50 Hz; `interface` gives the command u (zero-order hold); `leash_tension` the load cell.

alpha: from every taut window (the leash taut throughout), q is predicted `horizon_s` ahead with
domain.model's taut dynamics (explicit Euler at the sample interval) and the commands, and
compared with the measured q at the window's end. The cost is the mean of
|robot position error|^2 + |person position error|^2 + (l0 heading error)^2 [m^2]. The paper's
method samples alpha in [0, 1]^4 and keeps the best; a bounded quasi-Newton fit (scipy
L-BFGS-B) from the centre of the box is the faster alternative.

beta1, beta2: least squares of the measured taut tension on v . e_l, v = the model's taut
velocity (alpha-discounted command), exactly as domain.model.tension_model predicts it; sigma is
the residual standard deviation. Reported: robot and person position errors at the horizon
(RMS over windows) and the share of tension samples within +-sigma.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import NamedTuple

import numpy as np
from scipy import optimize

from domain.errors import InputError
from domain.gamepad import velocity_from_gamepad
from domain.model import TAUT, ModelParams, Q, U, leash_speed, person_position, taut_rates
from lcmtypes.sim_ground_truth_lcmt import sim_ground_truth_lcmt
from runtime.lcm_log import iter_messages


class IdentificationError(InputError):
    """The log cannot identify the model (too little of what the fit needs)."""


class _Alpha(NamedTuple):
    """Duck-types ModelParams for domain.model's taut functions with batched alpha."""

    alpha: tuple
    leash_length: float
    walk_offset: float = 0.0  # the paper's person, who walks along the leash


@dataclass(frozen=True)
class IdentificationConfig:
    horizon_s: float = 1.0  # prediction horizon of the alpha fit and the reported errors [s]
    window_stride_s: float = 0.2  # spacing of window starts [s]
    samples: int = 4096  # alpha candidates drawn uniformly in [0, 1]^4 [-]
    seed: int = 0
    chunk: int = 512  # candidates evaluated together (memory bound) [-]
    stiffness_min_tension: float = 15.0  # the leash stiffness fit uses pulls above this [N]


@dataclass
class Recording:
    """Time-aligned samples at the ground-truth rate."""

    t: np.ndarray  # [s]
    q: np.ndarray  # (N, 5) x, y, theta, phi, l (l clipped to l0)
    u: np.ndarray  # (N, 3) command held at each sample
    taut: np.ndarray  # (N,) bool, leash taut
    tension: np.ndarray  # (N,) measured tension at the sample [N], nan if none
    person: np.ndarray  # (N, 2) measured person position [m]
    distance: np.ndarray  # (N,) robot-person distance, not clipped [m]


@dataclass
class Result:
    alpha_sampled: tuple[float, ...]
    alpha_optimised: tuple[float, ...]
    cost_sampled: float  # [m^2]
    cost_optimised: float  # [m^2]
    time_sampled_s: float
    time_optimised_s: float
    beta1: float  # [N*s/m]
    beta2: float  # [N]
    sigma: float  # [N]
    within_sigma: float  # share of taut tension samples within +-sigma [-]
    robot_error_m: float  # RMS robot position error at the horizon, identified alpha [m]
    person_error_m: float  # RMS person position error at the horizon [m]
    robot_error_unit_alpha_m: float  # the same with alpha = 1 (no discount) [m]
    person_error_unit_alpha_m: float
    horizon_s: float
    windows: int
    tension_samples: int
    leash_stiffness: float  # [N/m], see fit_leash_stiffness

    def model_params(self, base: ModelParams) -> ModelParams:
        """`base` with the identified values, e.g. to write into a scenario's `model:`."""
        return replace(
            base, alpha=self.alpha_optimised, beta1=self.beta1, beta2=self.beta2, sigma=self.sigma
        )


def read_log(path: str | Path, leash_length: float) -> Recording:
    """Align the log's ground truth, commands and load-cell readings (zero-order hold)."""
    gts: list[sim_ground_truth_lcmt] = []
    cmds: list[tuple[int, tuple[float, float, float]]] = []
    cells: list[tuple[int, float]] = []
    for ev, m in iter_messages(path, ("sim_ground_truth", "interface", "leash_tension")):
        if ev.channel == "sim_ground_truth":
            gts.append(m)
        elif ev.channel == "interface":
            cmds.append((ev.timestamp, tuple(velocity_from_gamepad(m))))
        elif m.valid:
            cells.append((m.utime, m.tension))
    if len(gts) < 10 or not cmds:
        raise IdentificationError(f"{path}: needs sim_ground_truth and interface messages")
    t_us = np.array([g.utime for g in gts], dtype=np.int64)
    rx = np.array([[g.robot_x, g.robot_y, g.robot_theta] for g in gts])
    pxy = np.array([[g.person_x, g.person_y] for g in gts])
    d = rx[:, :2] - pxy
    l = np.minimum(np.hypot(d[:, 0], d[:, 1]), leash_length)
    phi = np.angle(np.exp(1j * (rx[:, 2] - np.arctan2(d[:, 1], d[:, 0]))))
    q = np.column_stack([rx, phi, l])
    c_t = np.array([c[0] for c in cmds])
    c_u = np.array([c[1] for c in cmds])
    k = np.searchsorted(c_t, t_us, side="right") - 1
    u = np.where((k >= 0)[:, None], c_u[np.maximum(k, 0)], 0.0)
    tension = np.full(len(gts), np.nan)
    if cells:
        f_t = np.array([c[0] for c in cells])
        f_v = np.array([c[1] for c in cells])
        j = np.searchsorted(f_t, t_us, side="right") - 1
        ok = (j >= 0) & (t_us - f_t[np.maximum(j, 0)] < 20_000)
        tension[ok] = f_v[j[ok]]
    taut = np.array([g.mode == TAUT for g in gts])
    return Recording(t_us * 1e-6, q, u, taut, tension, pxy, np.hypot(d[:, 0], d[:, 1]))


def _windows(rec: Recording, cfg: IdentificationConfig) -> tuple[np.ndarray, int, float]:
    dt = float(np.median(np.diff(rec.t)))
    h = max(1, round(cfg.horizon_s / dt))
    stride = max(1, round(cfg.window_stride_s / dt))
    taut = rec.taut.astype(int)
    run = np.convolve(taut, np.ones(h + 1, dtype=int), mode="valid")  # taut samples in window
    starts = np.flatnonzero(run == h + 1)
    return starts[::stride], h, dt


def predict(
    rec: Recording, starts: np.ndarray, h: int, dt: float, alpha: np.ndarray, l0: float
) -> np.ndarray:
    """Taut-model prediction h steps ahead for every (candidate, window): (M, W, 5)."""
    alpha = np.atleast_2d(alpha)
    a = tuple(alpha[:, i][:, None] for i in range(4))  # (M, 1) each
    p = _Alpha(a, l0)
    s = np.broadcast_to(rec.q[starts], (alpha.shape[0], len(starts), 5)).copy()
    for k in range(h):
        uk = rec.u[starts + k]
        r = taut_rates(Q(*(s[..., i] for i in range(5))), U(uk[:, 0], uk[:, 1], uk[:, 2]), p)
        for i in range(4):
            s[..., i] += dt * r[i]
    s[..., 4] = l0
    return s


def _errors(rec, starts, h, pred, l0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Robot position, person position and heading errors at the horizon, (M, W) each."""
    true = rec.q[starts + h]
    e_r = np.hypot(pred[..., 0] - true[:, 0], pred[..., 1] - true[:, 1])
    xh, yh = person_position(Q(*(pred[..., i] for i in range(5))))
    tp = rec.person[starts + h]
    e_p = np.hypot(xh - tp[:, 0], yh - tp[:, 1])
    e_th = np.angle(np.exp(1j * (pred[..., 2] - true[:, 2])))
    return e_r, e_p, e_th * l0


def alpha_cost(rec, starts, h, dt, alpha: np.ndarray, l0: float) -> np.ndarray:
    """Mean squared prediction error [m^2] per candidate alpha (M,)."""
    e_r, e_p, e_th = _errors(rec, starts, h, predict(rec, starts, h, dt, alpha, l0), l0)
    return (e_r**2 + e_p**2 + e_th**2).mean(axis=1)


def fit_tension(rec: Recording, alpha, l0: float) -> tuple[float, float, float, float, int]:
    """(beta1, beta2, sigma, share within +-sigma, samples) on taut samples."""
    ok = rec.taut & np.isfinite(rec.tension)
    q = Q(*(rec.q[ok][:, i] for i in range(5)))
    u = rec.u[ok]
    r = taut_rates(q, U(u[:, 0], u[:, 1], u[:, 2]), _Alpha(tuple(alpha), l0))
    v = np.asarray(leash_speed(q, r.x, r.y))
    f = rec.tension[ok]
    design = np.column_stack([v, np.ones_like(v)])
    (b1, b2), *_ = np.linalg.lstsq(design, f, rcond=None)
    resid = f - design @ np.array([b1, b2])
    sigma = float(np.sqrt(np.mean(resid**2)))
    return float(b1), float(b2), sigma, float(np.mean(np.abs(resid) <= sigma)), int(ok.sum())


def fit_leash_stiffness(rec: Recording, l0: float, min_tension: float) -> float:
    """k of `distance = l0 + F / k + c` on taut samples pulling at least `min_tension` [N/m]:
    how far the leash and the person's arm give under the pull, which perception's taut-leash
    pseudo-measurement of the person needs (`perception.tracking.leash_stiffness`)."""
    ok = rec.taut & np.isfinite(rec.tension) & (rec.tension >= min_tension)
    if ok.sum() < 10:
        raise IdentificationError(f"only {int(ok.sum())} taut samples above {min_tension:g} N")
    slope, _ = np.polyfit(rec.tension[ok], rec.distance[ok] - l0, 1)
    return float("inf") if slope <= 0 else float(1.0 / slope)


def prediction_errors(
    rec: Recording, alpha: np.ndarray, l0: float, cfg: IdentificationConfig
) -> tuple[np.ndarray, np.ndarray]:
    """RMS robot and person position errors [m] at `cfg.horizon_s` over the taut windows,
    one value per row of `alpha`."""
    starts, h, dt = _windows(rec, cfg)
    e_r, e_p, _ = _errors(rec, starts, h, predict(rec, starts, h, dt, alpha, l0), l0)
    return np.sqrt((e_r**2).mean(axis=1)), np.sqrt((e_p**2).mean(axis=1))


def identify(rec: Recording, l0: float, cfg: IdentificationConfig | None = None) -> Result:
    cfg = cfg or IdentificationConfig()
    starts, h, dt = _windows(rec, cfg)
    if len(starts) < 10:
        raise IdentificationError(
            f"only {len(starts)} taut windows of {cfg.horizon_s} s in the log"
        )
    # The paper's method: sample [0, 1]^4, keep the least mean squared error.
    t0 = time.perf_counter()
    cand = np.random.default_rng(cfg.seed).random((cfg.samples, 4))
    costs = np.concatenate(
        [
            alpha_cost(rec, starts, h, dt, cand[i : i + cfg.chunk], l0)
            for i in range(0, len(cand), cfg.chunk)
        ]
    )
    best = int(np.argmin(costs))
    t_sampled = time.perf_counter() - t0
    # Faster: bounded quasi-Newton from the box centre.
    t0 = time.perf_counter()
    sol = optimize.minimize(
        lambda a: float(alpha_cost(rec, starts, h, dt, a[None, :], l0)[0]),
        x0=np.full(4, 0.5),
        method="L-BFGS-B",
        bounds=[(0.0, 1.0)] * 4,
    )
    t_opt = time.perf_counter() - t0
    alpha = np.clip(sol.x, 0.0, 1.0)
    b1, b2, sigma, within, n_f = fit_tension(rec, alpha, l0)
    rms = prediction_errors(rec, np.vstack([alpha, np.ones(4)]), l0, cfg)
    return Result(
        tuple(float(v) for v in cand[best]),
        tuple(float(v) for v in alpha),
        float(costs[best]),
        float(sol.fun),
        t_sampled,
        t_opt,
        b1,
        b2,
        sigma,
        within,
        float(rms[0][0]),
        float(rms[1][0]),
        float(rms[0][1]),
        float(rms[1][1]),
        h * dt,
        len(starts),
        n_f,
        fit_leash_stiffness(rec, l0, cfg.stiffness_min_tension),
    )


def speed_along_leash(rec: Recording, alpha, l0: float) -> np.ndarray:
    """v . e_l of the model's taut velocity at every sample (for plots)."""
    q = Q(*(rec.q[:, i] for i in range(5)))
    r = taut_rates(q, U(rec.u[:, 0], rec.u[:, 1], rec.u[:, 2]), _Alpha(tuple(alpha), l0))
    return np.asarray(leash_speed(q, r.x, r.y))

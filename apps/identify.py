"""`python -m apps.identify LOG --out DIR [--model-scenario S]`: identify alpha, beta1, beta2 and
sigma from a recorded run (evaluation.identification; record one with `python -m sim.excitation`),
print them beside the paper's figures, and write `identification.json` and plots to DIR."""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from domain.model import ModelParams
from domain.scenario import Scenario
from evaluation.identification import (
    IdentificationConfig,
    Result,
    identify,
    predict,
    prediction_errors,
    read_log,
    speed_along_leash,
)
from runtime.cli import UserError, parser, run_main

PAPER = {
    "alpha": (0.8, 0.8, 0.6, 0.8),
    "beta1": 109.8,
    "beta2": 15.85,
    "sigma": 15.06,
    "within_sigma": 0.76,
    "robot_error_m": 0.023,
    "person_error_m": 0.176,
}


def plots(rec, res: Result, l0: float, out: Path) -> list[Path]:
    paths = []
    alpha = np.array(res.alpha_optimised)
    ok = rec.taut & np.isfinite(rec.tension)
    v = speed_along_leash(rec, alpha, l0)
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.scatter(v[ok], rec.tension[ok], s=2, alpha=0.3, label="measured (taut)")
    grid = np.linspace(v[ok].min(), v[ok].max(), 50)
    fit = res.beta1 * grid + res.beta2
    ax.plot(grid, fit, "r", label=f"F = {res.beta1:.1f} v + {res.beta2:.1f}")
    ax.fill_between(
        grid,
        fit - res.sigma,
        fit + res.sigma,
        color="r",
        alpha=0.15,
        label=f"±σ = {res.sigma:.1f} N ({100 * res.within_sigma:.0f} % inside)",
    )
    ax.set_xlabel("v · e_l [m/s]")
    ax.set_ylabel("tension [N]")
    ax.legend(fontsize=8)
    fig.tight_layout()
    paths.append(out / "tension_fit.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6, 6))
    ax.plot(rec.q[:, 0], rec.q[:, 1], "k", lw=0.8, label="robot")
    ax.plot(rec.person[:, 0], rec.person[:, 1], "b", lw=0.8, label="person")
    cfg = IdentificationConfig(horizon_s=res.horizon_s)
    dt = float(np.median(np.diff(rec.t)))
    h = round(cfg.horizon_s / dt)
    starts = np.flatnonzero(rec.taut[: len(rec.t) - h])[:: max(1, round(2.0 / dt))]
    pred = predict(rec, starts, h, dt, alpha, l0)[0]
    ax.plot(pred[:, 0], pred[:, 1], "r.", ms=3, label=f"predicted {res.horizon_s:g} s ahead")
    ax.set_aspect("equal")
    ax.legend(fontsize=8)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    fig.tight_layout()
    paths.append(out / "trajectories.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)
    return paths


def main(argv: Sequence[str] | None) -> int:
    ap = parser("apps.identify", __doc__.splitlines()[0])
    ap.add_argument("log", help="LCM log with sim_ground_truth, interface and leash_tension")
    ap.add_argument("--out", required=True, help="output folder")
    ap.add_argument("--scenario", default=None, help="scenario whose model gives l0 (default 1.2)")
    ap.add_argument("--samples", type=int, default=4096, help="alpha samples in [0, 1]^4")
    ap.add_argument("--horizon", type=float, default=1.0, help="prediction horizon [s]")
    args = ap.parse_args(argv)
    base = Scenario.load(args.scenario).model if args.scenario else ModelParams()
    if not Path(args.log).is_file():
        raise UserError(f"{args.log}: no such log")
    try:
        rec = read_log(args.log, base.leash_length)
        res = identify(
            rec,
            base.leash_length,
            IdentificationConfig(horizon_s=args.horizon, samples=args.samples),
        )
    except (ValueError, OSError) as exc:
        raise UserError(str(exc)) from None
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "identification.json").write_text(json.dumps({**asdict(res), "paper": PAPER}, indent=2))
    fmt = lambda a: "[" + ", ".join(f"{x:.2f}" for x in a) + "]"  # noqa: E731
    print(f"windows {res.windows} of {res.horizon_s:g} s, tension samples {res.tension_samples}")
    print(
        f"alpha sampled   {fmt(res.alpha_sampled)}  cost {res.cost_sampled:.4f} m^2 "
        f"({res.time_sampled_s:.1f} s)"
    )
    print(
        f"alpha optimised {fmt(res.alpha_optimised)}  cost {res.cost_optimised:.4f} m^2 "
        f"({res.time_optimised_s:.1f} s)   paper {fmt(PAPER['alpha'])}"
    )
    print(
        f"beta1 {res.beta1:.1f} N*s/m  beta2 {res.beta2:.2f} N  sigma {res.sigma:.2f} N  "
        f"within ±sigma {100 * res.within_sigma:.0f} %   paper 109.8, 15.85, 15.06, 76 %"
    )
    print(
        f"prediction error at {res.horizon_s:g} s: robot {res.robot_error_m:.3f} m, person "
        f"{res.person_error_m:.3f} m (alpha = 1: {res.robot_error_unit_alpha_m:.3f}, "
        f"{res.person_error_unit_alpha_m:.3f})"
    )
    for horizon in (0.5, 2.0):
        r, p = prediction_errors(
            rec, np.array(res.alpha_optimised), base.leash_length,
            IdentificationConfig(horizon_s=horizon),
        )  # fmt: skip
        print(f"prediction error at {horizon:g} s: robot {r[0]:.3f} m, person {p[0]:.3f} m")
    m = res.model_params(base)
    print(
        f"scenario model section: model: {{alpha: {fmt(m.alpha)}, beta1: {m.beta1:.1f}, "
        f"beta2: {m.beta2:.2f}, sigma: {m.sigma:.2f}}}"
    )
    print(
        f"leash + arm stiffness {res.leash_stiffness:.0f} N/m: "
        f"perception: {{tracking: {{leash_stiffness: {res.leash_stiffness:.0f}}}}}"
    )
    for p in plots(rec, res, base.leash_length, out):
        print(p)
    print(out)
    return 0


if __name__ == "__main__":
    run_main(main)

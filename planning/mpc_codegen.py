"""The fast local MPC's NLP compiled at build time (`make mpc`), loaded at run time.

CasADi evaluates the NLP's functions (cost, constraints, their derivatives) in its SX virtual
machine; compiled C evaluates them several times faster. The code is generated and compiled
once, by `python -m planning.mpc_codegen` (the `mpc` make target, a dependency of `types`),
into build/mpc/: never at run time, never into the source tree.

A library is named by the digest of the NLP it was generated from (its expressions serialized,
and CasADi's version), so a planner only ever loads the library of the NLP it builds; it then
also checks one evaluation of cost and constraints against the interpreted NLP. Without a
matching library (the make target not run, a scenario with other model parameters) the
planner uses the interpreted NLP and says so once in the log.

    python -m planning.mpc_codegen [--scenarios-dir DIR]
"""

from __future__ import annotations

import hashlib
import logging
import os
import shutil
import subprocess
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

if TYPE_CHECKING:
    from control.config import ControlConfig
    from domain.model import ModelParams
    from planning.config import LocalMpcConfig, SafePlanConfig

ROOT = Path(__file__).resolve().parents[1]
LIBRARY_DIR = ROOT / "build" / "mpc"
# What IPOPT evaluates (nlp_grad: the multipliers at the end); the exact Hessian (cold starts).
FUNCTIONS = ("nlp_f", "nlp_g", "nlp_grad", "nlp_grad_f", "nlp_jac_g", "nlp_hess_l")
COMPILER = "gcc"  # builds the libraries; without it the planner interprets its NLP
CHECK_RTOL = 1e-9  # compiled vs interpreted cost and constraints at a test point [-]
LOG = logging.getLogger(__name__)
_missing: set[str] = set()  # libraries already reported missing (one line each)


class CodegenError(RuntimeError):
    """The compiler failed, or a library does not compute its NLP."""


def can_compile() -> bool:
    """Whether this machine has the C compiler the libraries are built with."""
    return shutil.which(COMPILER) is not None


def nlp_digest(problem: dict) -> str:
    """A digest of the NLP's expressions (x, p -> f, g) and CasADi's version."""
    nlp = ca.Function("nlp", [problem["x"], problem["p"]], [problem["f"], problem["g"]])
    text = ca.__version__ + nlp.serialize()
    return hashlib.sha1(text.encode()).hexdigest()[:16]


def library_path(problem: dict, directory: Path = LIBRARY_DIR) -> Path:
    return directory / f"local_mpc_{nlp_digest(problem)}.so"


def compile_library(solver: ca.Function, library: Path) -> None:
    """The C of `solver`'s NLP functions, compiled into `library` (written under a temporary
    name and renamed, so that a reader never loads half a file)."""
    library.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=library.parent) as tmp:
        gen = ca.CodeGenerator("local_mpc.c", {"with_header": False})
        gen.add(solver.oracle())  # "nlp": what nlpsol loads a library by
        for name in FUNCTIONS:
            gen.add(solver.get_function(name))
        gen.generate(tmp + os.sep)
        built = Path(tmp) / library.name
        source = str(Path(tmp) / "local_mpc.c")
        cmd = [COMPILER, "-fPIC", "-shared", "-O1", source, "-o", str(built)]
        done = subprocess.run([*cmd, "-lm"], capture_output=True, text=True)
        if done.returncode != 0:
            raise CodegenError(f"{COMPILER} failed on the local MPC: {done.stderr.strip()[:400]}")
        os.replace(built, library)


def check_library(problem: dict, library: Path) -> None:
    """Raise CodegenError unless the library's cost and constraints equal the NLP's at a
    fixed test point (the digest in its name says which NLP it is; this says it computes it)."""
    x, p = problem["x"], problem["p"]
    rng = np.random.default_rng(0)
    xv, pv = rng.uniform(0.1, 1.0, x.numel()), rng.uniform(0.1, 1.0, p.numel())
    ref = ca.Function("ref", [x, p], [problem["f"], problem["g"]])
    want = np.concatenate([v.full().ravel() for v in ref(xv, pv)])
    try:
        f_lib, g_lib = ca.external("nlp_f", str(library)), ca.external("nlp_g", str(library))
        got = np.concatenate([f_lib(xv, pv).full().ravel(), g_lib(xv, pv).full().ravel()])
    except RuntimeError as exc:  # not loadable, or other dimensions
        raise CodegenError(f"{library.name} does not compute the NLP it is named after") from exc
    if got.shape != want.shape or not np.allclose(got, want, rtol=CHECK_RTOL, atol=1e-12):
        raise CodegenError(f"{library.name} does not compute the NLP it is named after")


def find_library(problem: dict, directory: Path = LIBRARY_DIR) -> Path | None:
    """The checked library of this NLP, or None (said once per NLP: the caller then uses the
    interpreted NLP)."""
    library = library_path(problem, directory)
    try:
        if not library.exists():
            raise CodegenError(f"no {library.name} in {directory} (make mpc builds it)")
        check_library(problem, library)
    except CodegenError as exc:
        if library.name not in _missing:
            _missing.add(library.name)
            LOG.warning("local MPC: interpreted NLP, slower: %s", str(exc).splitlines()[0])
        return None
    return library


def ensure_library(
    params: ModelParams,
    local: LocalMpcConfig,
    safe: SafePlanConfig,
    control: ControlConfig,
    say: Callable[[str], None] = lambda line: None,
) -> Path:
    """The library of the fast planner's NLP for these settings, compiled and checked if
    missing (`say` gets one line on what was done); also for a benchmark's variant, so that
    it is timed compiled like the default."""
    from planning.local_mpc import FastLocalPlanner, fast_solver_options

    planner = FastLocalPlanner(params, replace(local, compiled=False), safe, control)
    library = library_path(planner.nlp.problem)
    if library.exists():
        say(f"local MPC: {library.relative_to(ROOT)} is up to date")
        return library
    say(f"local MPC: compiling {library.relative_to(ROOT)} (about a minute)")
    solver = planner.nlp.solver(fast_solver_options(local, warm=False, realtime=False))
    compile_library(solver, library)
    check_library(planner.nlp.problem, library)
    return library


def main(argv: Sequence[str] | None) -> int:
    from control.config import ControlConfig
    from domain.model import ModelParams
    from domain.scenario import Scenario
    from planning.config import PlanningConfig
    from runtime.cli import parser

    ap = parser("planning.mpc_codegen", __doc__.splitlines()[0])
    ap.add_argument("--scenarios-dir", default=str(ROOT / "scenarios"), help="[scenarios/]")
    args = ap.parse_args(argv)
    if not can_compile():
        print(f"local MPC: no {COMPILER}, nothing compiled (the planner interprets the NLP)")
        return 0
    # The defaults, and every bundled scenario's planner (most share the defaults' NLP).
    setups = [(ModelParams(), PlanningConfig(), ControlConfig())]
    for path in sorted(Path(args.scenarios_dir).glob("*/scenario.yaml")):
        s = Scenario.load(path)
        planning = s.section("planning", PlanningConfig)
        setups.append((s.model, planning, s.section("control", ControlConfig)))
    done: set[Path] = set()
    said: set[str] = set()

    def say_once(line: str) -> None:  # most setups share one library
        if line not in said:
            said.add(line)
            print(line, flush=True)

    for params, cfg, control in setups:
        done.add(ensure_library(params, cfg.local, cfg.safe, control, say=say_once))
    for stale in set(LIBRARY_DIR.glob("local_mpc_*.so")) - done:  # of NLPs no longer built
        stale.unlink()
    return 0


if __name__ == "__main__":
    from runtime.cli import run_main

    run_main(main)

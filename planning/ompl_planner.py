"""The OMPL global search (issue 5), kept as an option (`planner: rrtconnect | bitstar |
rrtstar`): geometric planning over vertices v = (x_h, y_h, psi, l) with the exact pair motions
of `planning.pair_motions` as edges: a taut Dubins curve of the person between two taut
vertices, or slack robot move to the pull start, straight taut pull, slack move to the next
vertex. `taut_only` keeps only taut vertices and Dubins edges.

Vertices sample l up to above l0 (l >= l0 means taut) so that a share of them is taut and
Dubins edges can join them. The edges are directed (the person only moves toward the robot);
OMPL's own path simplifier splits edges at interpolated states, which is only sound for
straight-line motions, so a greedy vertex shortcut that checks every edge it makes replaces it.

Determinism: OMPL draws from one process-global RNG. It is re-seeded with `cfg.seed` before
every plan (OMPL then complains that sampling already started: its log is silenced around
the call), so the samples, and a first-solution planner's path, are a function of the query
whatever ran before; measured: the same path after other plans in one process. An optimizing
planner (bitstar, rrtstar) stops at its time limit, so its path still depends on the clock:
in lockstep only `rrtconnect` repeats.

Measured before the lattice search replaced it (paper_doorway full mission, 0.5 s): RRT-Connect
37/40 solved, p50 45-100 ms, p95 283 ms; BIT* 29/40; RRT* 10/20; PRM* 0/8 in 3 s (its roadmap is
undirected, wrong for these edges); kinodynamic RRT over domain.model.step 0/2 in 10 s.
"""

from __future__ import annotations

import itertools
import math
import time
from typing import TYPE_CHECKING

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from domain.model import ModelParams
from domain.se2 import wrap_angle
from planning.lattice_planner import SearchResult
from planning.pair_motions import PairMotions

if TYPE_CHECKING:
    from planning.global_planner import GlobalPlannerConfig

PLANNERS = {
    "rrtconnect": og.RRTConnect,
    "bitstar": og.BITstar,
    "rrtstar": og.RRTstar,
}
# Vertices sample l in [min_leash, l0 + TAUT_SHARE/(1-TAUT_SHARE) (l0 - min_leash)], l >= l0
# meaning taut, so that a share of the sampled vertices is taut and Dubins edges can join them.
TAUT_SHARE = 0.15
LOCKSTEP_TIME_LIMIT = 5.0  # OMPL's limit when not in real-time mode [s]

ou.setLogLevel(ou.LOG_WARN)


class _MotionValidator(ob.MotionValidator):
    def __init__(self, si, motions: PairMotions) -> None:
        super().__init__(si)
        self._motions = motions

    def checkMotion(self, s1, s2, *last_valid) -> bool:
        a = (s1[0], s1[1], s1[2], s1[3])
        b = (s2[0], s2[1], s2[2], s2[3])
        return self._motions.edge_kind(a, b) != 0


def shortcut(vertices: list[tuple], motions: PairMotions, deadline: float) -> list[tuple]:
    """Greedy simplification: from each kept vertex jump to the farthest later vertex that an
    edge reaches. OMPL's own simplifier cuts edges at interpolated points, which is only sound
    for straight-line motions; this one checks every edge it makes."""
    out = [vertices[0]]
    i = 0
    while i < len(vertices) - 1:
        j = len(vertices) - 1
        while j > i + 1 and (
            time.perf_counter() > deadline or motions.edge_kind(vertices[i], vertices[j]) == 0
        ):
            j -= 1
        out.append(vertices[j])
        i = j
    return out


def ompl_search(
    motions: PairMotions,
    params: ModelParams,
    cfg: GlobalPlannerConfig,
    start: tuple[float, float, float, float],  # (x_h, y_h, psi, l)
    goal: tuple[float, float, float],  # the person's final (x_h, y_h, psi), taut
    extent: tuple[float, float, float, float],
    t0: float,
    time_limit: float,
) -> SearchResult:
    """An OMPL path start -> goal within time_limit [s] from t0, expanded into samples."""
    ou.setLogLevel(ou.LOG_NONE)  # re-seeding after the first plan makes OMPL complain
    ou.RNG.setSeed(cfg.seed)
    ou.setLogLevel(ou.LOG_WARN)
    l0 = params.leash_length
    l_low = l0 if cfg.taut_only else params.min_leash
    l_high = l0 + (l0 - params.min_leash) * TAUT_SHARE / (1.0 - TAUT_SHARE)
    space = ob.RealVectorStateSpace(4)
    bounds = ob.RealVectorBounds(4)
    x_min, x_max, y_min, y_max = extent
    for k, (lo, hi) in enumerate(((x_min, x_max), (y_min, y_max), (-math.pi, math.pi))):
        bounds.setLow(k, lo)
        bounds.setHigh(k, hi)
    bounds.setLow(3, l_low)
    bounds.setHigh(3, l_high)
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)
    ss.setStateValidityChecker(motions.state_valid)
    si = ss.getSpaceInformation()
    validator = _MotionValidator(si, motions)
    si.setMotionValidator(validator)
    s, g = space.allocState(), space.allocState()
    s[0], s[1], s[2], s[3] = start[0], start[1], wrap_angle(start[2]), start[3]
    g[0], g[1], g[2], g[3] = goal[0], goal[1], wrap_angle(goal[2]), l0
    ss.setStartAndGoalStates(s, g)
    # RRT-Connect stops at its first solution; the optimizing planners spend the whole limit.
    objective = ob.PathLengthOptimizationObjective(si)
    if cfg.planner == "rrtconnect":
        objective.setCostThreshold(ob.Cost(math.inf))
    ss.setOptimizationObjective(objective)
    ss.setPlanner(PLANNERS[cfg.planner](si))
    ss.setup()
    search_time = time_limit - cfg.simplify_time - (time.perf_counter() - t0)
    if search_time <= 0.0:
        return SearchResult(None, None, "time limit spent before the search", 0)
    ss.solve(search_time)
    if not ss.haveExactSolutionPath():
        return SearchResult(None, None, f"no path found within {time_limit:.2f} s", 0)
    vertices = [(v[0], v[1], v[2], v[3]) for v in ss.getSolutionPath().getStates()]
    vertices = shortcut(vertices, motions, t0 + time_limit)
    samples: list[tuple] = []
    for a, b in itertools.pairwise(vertices):
        kind = motions.edge_kind(a, b)
        if kind == 0:  # OMPL handed back an edge our validator rejects: never pass it on
            return SearchResult(None, None, "planner returned an invalid edge", 0)
        samples += motions.expand(a, b, kind, cfg.waypoint_spacing)
    gx, gy, gpsi = goal
    samples.append((gx + l0 * math.cos(gpsi), gy + l0 * math.sin(gpsi), gx, gy, 1))
    final_q = np.array([*samples[-1][:2], gpsi, 0.0, l0])
    return SearchResult(samples, final_q, "", 0)

"""Hybrid A* over a lattice of the pair's motion primitives (issue 10; the paper's A* made fast
the way Nav2's Smac Hybrid-A* is): the default global search.

A search state is the taut pair: the person's position (continuous) and the leash direction
psi = psi_start + k * dpsi on `heading_bins` headings; states are merged in bins of
`cell_size` x `cell_size` x one heading. Edges are exact motions of `domain.model`
(`planning.pair_motions`):
- taut primitives: the person walks `primitive_length` on a straight line or on an arc turning
  1..3 heading bins, never tighter than the taut turning radius l0 / tan(max_pull_angle), the
  robot l0 ahead on the tangent; cost = the person's path / comfortable_speed;
- slack repositionings: the person stands while the robot walks round it to another leash
  direction (15..180 deg); cost = the robot's path / reposition_speed + 2 switch penalties;
- from a slack start, the robot's walk out to the leash length at any heading;
- to the goal: a Dubins shot of the taut person (checked like every edge) from any state
  within `shot_range`, the arrival of a state in the goal region, or a last slack
  repositioning to the final configuration (`planning.goal_config`);
- in a search with `leaps` (the planner's second one, when the lattice alone was cut short by
  its budget or exhausted beyond a pinch), from states hemmed in by walls, away from the
  goal: Dubins leaps of the taut person `leap_lengths` along its shortest walk, to the
  lattice heading nearest the leap's chord, so that a corridor between two lattice headings
  is passed whatever the start's heading (held-out mit_route_04: a 12 m corridor at ~48 deg,
  passed or not within the budget as the start moved by a millimetre).
The cost is therefore the pair's time to goal. The heuristic is the person's walking distance
to the goal over the inflated map (`planning.person_reach`, a 2-D Dijkstra) at the comfortable
speed: a lower bound, so with `heuristic_weight` 1 the route found is the cheapest on the
lattice. Edges are checked lazily, when their end is taken from the open list (most pushed
edges never are). Ties break by insertion order: the search, and the path, are a function of
its inputs; only `deadline` (real-time mode) can cut it short by the clock. A search cut short
by its budget keeps its open list and can be resumed (`run` again) with a new budget, until it
finds a route or is exhausted: exhaustion proves that no route is left on the lattice.
"""

from __future__ import annotations

import heapq
import itertools
import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from domain.model import SLACK, TAUT, ModelParams
from domain.se2 import wrap_angle
from planning.goal_config import FinalConfig
from planning.pair_motions import PairMotions, turn_radius
from planning.person_reach import PersonReach

if TYPE_CHECKING:
    from planning.global_planner import GlobalPlannerConfig

MAX_TURN_BINS = 3  # taut primitives turn by up to this many heading bins [-]
REPOSITION_TURNS = (2, 4, 8, 12, 16, 20, 24)  # slack repositionings, in 48ths of a turn [-]
GOAL_RADIUS_SHARE = 0.3  # a state with the person this share of the tolerance from the goal
#                          has arrived [-]
CLOCK_EVERY = 64  # expansions between two reads of the clock in real-time mode [-]
SHORTCUT_TRIES = 8  # Dubins shortcuts tried from each state of the path [-]

# Edge kinds, as stored with each search state.
_START, _TAUT, _REPOSITION, _SHOT, _FINAL, _BUNDLE, _LEAP = range(7)


@dataclass(frozen=True)
class SearchResult:
    samples: list[tuple] | None  # (robot x, robot y, person x, person y, mode), start to end
    final_q: np.ndarray | None  # the exact final q when the search ended on a given one
    reason: str  # why there is no path, or a note on the one found
    expansions: int
    exhausted: bool = False  # no path: every state the lattice reaches was expanded (a proof
    #                          of no route in the lattice's model, not a budget running out)


def arc_pose(px: float, py: float, psi: float, kappa: float, s: float) -> tuple:
    """The person's pose after walking s [m] from (px, py, psi) on curvature kappa [1/m]."""
    if kappa == 0.0:
        return px + s * math.cos(psi), py + s * math.sin(psi), psi
    h = psi + kappa * s
    return px + (math.sin(h) - math.sin(psi)) / kappa, py - (math.cos(h) - math.cos(psi)) / kappa, h


class LatticeSearch:
    def __init__(
        self,
        motions: PairMotions,
        params: ModelParams,
        cfg: GlobalPlannerConfig,
        reach: PersonReach,
        final: FinalConfig,
        tolerance: float,
        q_start: np.ndarray,
        person_start: tuple[float, float],
        *,
        leaps: bool = False,
    ) -> None:
        self.m = motions
        self.leaps = leaps and bool(cfg.leap_lengths)
        self.fp = motions.fp
        self.cfg = cfg
        self.reach = reach
        self.final = final
        self.q_start = q_start
        self.l0 = params.leash_length
        self.n_bins = cfg.heading_bins
        self.dpsi = 2.0 * math.pi / cfg.heading_bins
        self.psi0 = float(q_start[2] - q_start[3])
        self.person_start = person_start
        self.goal_radius = GOAL_RADIUS_SHARE * tolerance
        radius = turn_radius(params, cfg.max_pull_angle)
        # (heading bins turned, curvature, person path length) per taut primitive.
        self.primitives = [(0, 0.0, cfg.primitive_length)]
        for turn in range(1, MAX_TURN_BINS + 1):
            length = max(cfg.primitive_length, radius * turn * self.dpsi)
            for sign in (1, -1):
                self.primitives.append((sign * turn, sign * turn * self.dpsi / length, length))
        # Precomputed per heading bin (the lattice's headings repeat): the robot's offset from
        # its person, and each taut primitive's (turn, end offset of the person, of the robot,
        # cost), so that an expansion is additions and look-ups.
        self.robot_offset = [
            (self.l0 * math.cos(self.psi(k)), self.l0 * math.sin(self.psi(k)))
            for k in range(self.n_bins)
        ]
        self.primitive_ends = []
        for k in range(self.n_bins):
            ends = []
            for j, (turn, kappa, length) in enumerate(self.primitives):
                x, y, _ = arc_pose(0.0, 0.0, self.psi(k), kappa, length)
                rx, ry = self.robot_offset[(k + turn) % self.n_bins]
                ends.append((j, turn, x, y, x + rx, y + ry, length / cfg.comfortable_speed))
            self.primitive_ends.append(ends)
        scale = self.n_bins / 48.0
        self.reposition_turns = sorted(
            {round(sign * t * scale) for t in REPOSITION_TURNS for sign in (1, -1)} - {0},
            key=lambda turn: (abs(turn), turn),
        )
        # The clear final heading nearest each whole degree (free-heading goals).
        self.nearest_heading = (
            [final.nearest_heading(math.radians(d)) for d in range(360)] if final.headings else []
        )
        self.inv_speed = 1.0 / cfg.comfortable_speed
        self.weight = cfg.heuristic_weight * self.inv_speed
        self.tie = itertools.count()
        self.begin()

    # --- geometry ---------------------------------------------------------------------------
    def psi(self, k: int) -> float:
        return self.psi0 + k * self.dpsi

    def robot(self, px: float, py: float, psi: float) -> tuple[float, float]:
        return px + self.l0 * math.cos(psi), py + self.l0 * math.sin(psi)

    def robot_at(self, px: float, py: float, k: int) -> tuple[float, float]:
        """The taut robot of the person at (px, py) on heading bin k."""
        dx, dy = self.robot_offset[k % self.n_bins]
        return px + dx, py + dy

    def key(self, px: float, py: float, k: int) -> tuple[int, int, int]:
        c = self.cfg.cell_size
        return math.floor(px / c), math.floor(py / c), k % self.n_bins

    def taut_clear(self, px: float, py: float, psi: float, kappa: float, length: float) -> bool:
        """The taut primitive, sphere-traced: the pair's points move at most `sweep` times the
        person's path, so a sample's clearance bounds the step to the next."""
        m, l0 = self.m, self.l0
        pair_slack, inset = self.fp.pair_slack, m.arc_inset(kappa)
        half_step, step, sweep = 0.5 * self.fp.step, self.fp.step, m.sweep
        cos, sin = math.cos, math.sin
        s = 0.0
        while True:
            # arc_pose and pose_slack inlined: the search's innermost loop.
            if kappa == 0.0:
                x, y, h = px + s * cos(psi), py + s * sin(psi), psi
            else:
                h = psi + kappa * s
                x = px + (sin(h) - sin(psi)) / kappa
                y = py - (cos(h) - cos(psi)) / kappa
            slack = pair_slack(x, y, x + l0 * cos(h), y + l0 * sin(h), inset)
            if slack < 0.0:
                return False
            if s >= length:
                return True
            s = min(s + max(slack + half_step, step) / sweep, length)

    def in_goal_region(self, px: float, py: float) -> bool:
        gx, gy = self.final.person
        return math.hypot(px - gx, py - gy) <= self.goal_radius

    # --- search ------------------------------------------------------------------------------
    def begin(self) -> None:
        """The open list at the start: the start state, or from a slack start the robot's
        walks out to the leash length at every heading."""
        cfg = self.cfg
        px0, py0 = self.person_start
        # states[i] = (px, py, k, parent, edge kind, edge data)
        self.states: list[tuple] = [(px0, py0, 0, -1, _START, None)]
        self.heap: list[tuple] = []
        self.closed: set[tuple[int, int, int]] = set()
        self.shot_tried: set[tuple[int, int, int]] = set()
        self.leap_tried: set[tuple[int, int, int]] = set()
        self.best_shot: tuple[float, int] | None = None
        self.expansions = 0
        self.draped = False
        if self.q_start[4] >= self.l0 - 1e-6:
            self.push(self.heap, 0.0, (px0, py0, 0, -1, _START, None))
        else:
            r0 = (float(self.q_start[0]), float(self.q_start[1]))
            # A slack leash round a corner (robot and person each side of a jamb): the walks
            # out of the start straighten it (`PairMotions.reposition`, draped).
            self.draped = self.fp.leash_slack(px0, py0, *r0) < 0.0
            for k in range(self.n_bins):
                r1 = self.robot(px0, py0, self.psi(k))
                cost = math.dist(r0, r1) / cfg.reposition_speed + cfg.switch_penalty_s
                self.push(self.heap, cost, (px0, py0, k, 0, _REPOSITION, (r0, r1, False)))

    def run(self, deadline: float | None = None) -> SearchResult:
        """Search on with a budget of cfg.max_expansions more expansions (and, in real time,
        until `deadline`): from the start on the first call, from where the last call stopped
        on the next ones (the open list is kept), so that a search cut short by its budget
        can be resumed until it finds a route or is exhausted."""
        cfg, final = self.cfg, self.final
        states, heap, closed, shot_tried = self.states, self.heap, self.closed, self.shot_tried
        leap_tried = self.leap_tried
        budget = self.expansions + cfg.max_expansions
        out_of_budget = False
        while heap:
            popped = heapq.heappop(heap)
            _, _, g, entry = popped
            px, py, k, parent, kind, _ = entry
            if kind == _BUNDLE:
                g_parent = g - self.reposition_cost(0.0, self.reposition_turns[0] * self.dpsi)
                self.expand_repositionings(heap, closed, g_parent, px, py, k, parent)
                continue
            key = self.key(px, py, k)
            if kind != _FINAL and kind != _SHOT and key in closed:
                continue
            checked = self.check(entry, states)
            if checked is None:
                continue
            entry, extra = checked
            if extra > 0.0:  # a repositioning that had to tuck in: dearer than pushed
                self.push(heap, g + extra, entry, h=0.0 if kind == _FINAL else None)
                continue
            if kind in (_SHOT, _FINAL):
                states.append(entry)
                return self.result(states, len(states) - 1, self.expansions, "")
            if self.expansions >= budget or (
                deadline is not None
                and self.expansions % CLOCK_EVERY == 0
                and time.perf_counter() > deadline
            ):
                # Put back unexpanded (checked: a resumed search takes it first again).
                heapq.heappush(heap, (popped[0], popped[1], g, entry))
                out_of_budget = True
                break
            index = 0 if parent < 0 else len(states)
            if parent >= 0:
                states.append(entry)
            closed.add(key)
            self.expansions += 1
            psi = self.psi(k)
            if self.in_goal_region(px, py):
                if final.psi is None and final.leash >= self.l0 - 1e-9:
                    return self.result(states, index, self.expansions, "")
                if (
                    final.leash >= self.l0 - 1e-9
                    and abs(wrap_angle(psi - final.psi)) <= 0.5 * self.dpsi + 1e-9
                ):
                    return self.result(states, index, self.expansions, "")
                if not cfg.taut_only:
                    r0, r1 = self.robot(px, py, psi), self.final_robot(px, py)
                    cost = math.dist(r0, r1) / cfg.reposition_speed + cfg.switch_penalty_s
                    self.push(heap, g + cost, (px, py, k, index, _FINAL, (r0, r1, False)), h=0.0)
            # One shot per 2 x 2 cells and 2 headings: neighbours' shots mostly agree.
            c2 = 2.0 * cfg.cell_size
            shot_key = (math.floor(px / c2), math.floor(py / c2), (k % self.n_bins) // 2)
            if shot_key not in shot_tried:
                shot_tried.add(shot_key)
                shot = self.shot(px, py, psi)
                if shot is not None:
                    length, target = shot
                    cost = g + length * self.inv_speed
                    self.push(heap, cost, (*target[:2], k, index, _SHOT, target), h=0.0)
                    if self.best_shot is None or cost < self.best_shot[0]:
                        self.best_shot = (cost, index)
            else:
                shot = None
            hemmed = self.expand(heap, closed, g, px, py, k, psi, index)
            if self.leaps and hemmed and shot is None and shot_key not in leap_tried:
                leap_tried.add(shot_key)
                leap = self.leap(px, py, psi)
                if leap is not None:
                    length, x, y, k1 = leap
                    self.push(heap, g + length * self.inv_speed, (x, y, k1, index, _LEAP, None))
        expansions = self.expansions
        if self.best_shot is not None:
            # Out of budget with a route to the goal in hand: the best one found.
            cost, index = self.best_shot
            target = self.shot_target(*states[index][:2], self.psi(states[index][2]))
            states.append((target[0], target[1], states[index][2], index, _SHOT, target))
            note = f"search budget spent after {expansions} expansions: best route found so far"
            return self.result(states, len(states) - 1, expansions, note)
        if not out_of_budget:
            motions = "taut motions" if cfg.taut_only else "taut and slack motions"
            reason = (
                "no route for the pair: the person has a passage, but the lattice is exhausted: "
                f"all {expansions} states its {motions} reach ({self.n_bins} headings, "
                f"{cfg.cell_size:.2f} m cells) expanded"
            )
            return SearchResult(None, None, reason, expansions, exhausted=True)
        if expansions >= budget:
            reason = f"no path found within {expansions} expansions"
        else:
            reason = f"no path found within {cfg.time_limit:.2f} s ({expansions} expansions)"
        return SearchResult(None, None, reason, expansions)

    def push(self, heap: list, g: float, entry: tuple, h: float | None = None) -> None:
        if h is None:
            h = self.heuristic(entry[0], entry[1], self.psi(entry[2]))
        if h == math.inf:
            return
        heapq.heappush(heap, (g + h, next(self.tie), g, entry))

    def heuristic(self, px: float, py: float, psi: float) -> float:
        """A lower bound on the time to goal (times heuristic_weight): the person's 2-D walk;
        near the goal, Smac-style, at least the obstacle-free Dubins path to the final heading,
        unless a slack repositioning (its switch penalties at least) turns the pair cheaper."""
        far = self.far_heuristic(px, py)
        return far if far is not None else self.near_heuristic(px, py, psi)

    def near_heuristic(self, px: float, py: float, psi: float) -> float:
        """The heuristic within the shot range of the goal (where `far_heuristic` is None)."""
        walk = self.reach.distance(px, py)
        gx, gy = self.final.person
        if self.final.psi is not None:
            dubins = self.m.dubins_length((px, py, psi, self.l0), (gx, gy, self.final.psi))
            switches = 1.0  # the last repositioning
        else:
            bearing = math.atan2(gy - py, gx - px)
            dubins = min(
                self.m.dubins_length((px, py, psi), (gx, gy, self.final_heading(h)))
                for h in (bearing, psi)
            )
            switches = 2.0  # a repositioning on the way
        penalty = switches * self.cfg.switch_penalty_s * self.cfg.comfortable_speed
        return max(walk, min(dubins, walk + penalty)) * self.weight

    def far_heuristic(self, px: float, py: float) -> float | None:
        """The heuristic where it does not depend on the leash direction (beyond the shot
        range, or no walk to the goal); None nearer."""
        walk = self.reach.distance(px, py)
        gx, gy = self.final.person
        if walk == math.inf or abs(gx - px) + abs(gy - py) > self.cfg.shot_range:
            return walk * self.weight
        return None

    def expand(self, heap, closed, g, px, py, k, psi, index) -> bool:
        """Push the state's taut primitives and its repositionings; True when a primitive
        ends in a wall (the state is hemmed in: a leap may pass where they cannot)."""
        cfg = self.cfg
        hemmed = False
        ends_clear, floor, c, n = self.fp.ends_clear, math.floor, cfg.cell_size, self.n_bins
        far_heuristic, heappush, tie = self.far_heuristic, heapq.heappush, self.tie
        for j, turn, dx, dy, rx, ry, cost in self.primitive_ends[k % n]:
            x, y = px + dx, py + dy
            # Ends in a wall are dropped at once; the edge itself is traced when taken.
            if not ends_clear(x, y, px + rx, py + ry):
                hemmed = True
                continue
            if (floor(x / c), floor(y / c), (k + turn) % n) not in closed:  # self.key inlined
                # self.push inlined
                h = far_heuristic(x, y)
                if h is None:
                    h = self.near_heuristic(x, y, self.psi(k + turn))
                if h != math.inf:
                    entry = (x, y, k + turn, index, _TAUT, j)
                    heappush(heap, (g + cost + h, next(tie), g + cost, entry))
        if cfg.taut_only:
            return hemmed
        # The repositionings all keep the person (and so h) where it is: one entry, at the
        # cheapest one's cost, stands for them until it is taken (most never are).
        cheapest = self.reposition_cost(psi, self.psi(k + self.reposition_turns[0]))
        self.push(heap, g + cheapest, (px, py, k, index, _BUNDLE, None))
        return hemmed

    def reposition_cost(self, psi0: float, psi1: float) -> float:
        chord = 2.0 * self.l0 * abs(math.sin(0.5 * (psi1 - psi0)))
        return chord / self.cfg.reposition_speed + 2.0 * self.cfg.switch_penalty_s

    def expand_repositionings(self, heap, closed, g, px, py, k, index) -> None:
        r0 = self.robot_at(px, py, k)
        cx, cy, _ = self.key(px, py, k)
        h = self.far_heuristic(px, py)  # the person stands: the same for every direction
        for turn in self.reposition_turns:
            if (cx, cy, (k + turn) % self.n_bins) in closed:
                continue
            r1 = self.robot_at(px, py, k + turn)
            cost = self.reposition_cost(self.psi(k), self.psi(k + turn))
            entry = (px, py, k + turn, index, _REPOSITION, (r0, r1, False))
            self.push(heap, g + cost, entry, h=h)

    def check(self, entry: tuple, states: list) -> tuple[tuple, float] | None:
        """(the entry, the cost it has beyond what was pushed) when its edge is clear, None
        when blocked. A repositioning's entry gains its corners (tucked in: dearer)."""
        px, py, k, parent, kind, data = entry
        if kind in (_START, _SHOT, _LEAP):  # shots and leaps are checked when pushed
            return entry, 0.0
        if kind == _TAUT:
            ppx, ppy, pk = states[parent][:3]
            _, kappa, length = self.primitives[data]
            clear = self.taut_clear(ppx, ppy, self.psi(pk), kappa, length)
            return (entry, 0.0) if clear else None
        r0, r1, done = data[:3]
        if done:
            return entry, 0.0
        corners = self.m.reposition(px, py, r0, r1, draped=self.draped and parent == 0)
        if corners is None:
            return None
        path = sum(math.dist(a, b) for a, b in itertools.pairwise(corners))
        extra = (path - math.dist(r0, r1)) / self.cfg.reposition_speed
        return (px, py, k, parent, kind, (r0, r1, True, corners)), extra

    def final_robot(self, px: float, py: float) -> tuple[float, float]:
        psi, ell = self.final.psi, self.final.leash
        return px + ell * math.cos(psi), py + ell * math.sin(psi)

    def shot_target(self, px: float, py: float, psi: float) -> tuple[float, float, float]:
        gx, gy = self.final.person
        if self.final.psi is not None:
            return gx, gy, self.final.psi
        bearing = math.atan2(gy - py, gx - px)
        if self.m.pose_slack(gx, gy, bearing, self.l0) >= 0.0:
            return gx, gy, bearing  # straight on when the pair fits there that way
        return gx, gy, self.final_heading(bearing)

    def final_heading(self, psi: float) -> float:
        """The clear final heading nearest psi (to the degree), for a free-heading goal."""
        return self.nearest_heading[int(math.degrees(psi) % 360.0) % 360]

    def shot(self, px: float, py: float, psi: float) -> tuple[float, tuple] | None:
        """(person path length, target) of a clear Dubins shot of the taut person to the goal,
        None when it is out of range, behind something, or blocked."""
        gx, gy = self.final.person
        d = math.hypot(gx - px, gy - py)
        if d > self.cfg.shot_range or d < 1e-6:
            return None
        if self.final.psi is not None and self.final.leash < self.l0 - 1e-9:
            return None  # a slack final configuration is reached by a repositioning
        # The person's 2-D walk much longer than the straight line: a wall is in the way.
        if self.reach.distance(px, py) > 1.2 * d + 2.0 * self.cfg.cell_size:
            return None
        target = self.shot_target(px, py, psi)
        a, b = (px, py, psi, self.l0), (*target, self.l0)
        if not self.m.dubins_clear(a, b):
            return None
        return self.m.dubins_length(a, b), target

    def leap(self, px: float, py: float, psi: float) -> tuple[float, float, float, int] | None:
        """(person path length, x, y, heading bin) of the longest clear Dubins leap of the
        taut person along its shortest walk, ending on the lattice heading nearest the leap's
        chord; None when every one is blocked (or cuts a corner), and within the shot range
        of the goal, where shots and the lattice's own arrivals end the route."""
        gx, gy = self.final.person
        if abs(gx - px) + abs(gy - py) <= self.cfg.shot_range:
            return None
        for walk in self.cfg.leap_lengths:
            target = self.reach.ahead(px, py, walk)
            if target is None:
                return None
            x, y = target
            if math.hypot(x - px, y - py) < 0.5 * walk:
                continue  # the walk turns back on itself: round a corner, not along it
            k1 = round((math.atan2(y - py, x - px) - self.psi0) / self.dpsi)
            a, b = (px, py, psi, self.l0), (x, y, self.psi(k1), self.l0)
            if self.m.dubins_clear(a, b):
                return self.m.dubins_length(a, b), x, y, k1
        return None

    # --- the path ---------------------------------------------------------------------------
    def pose(self, state: tuple) -> tuple[float, float, float]:
        """(x_h, y_h, psi) of a search state."""
        return (*state[:2], state[5][2] if state[4] == _SHOT else self.psi(state[2]))

    def smoothed(self, chain: list) -> list[tuple]:
        """(from pose, to pose, state) per edge, each taut run of lattice primitives shortcut
        by the clear Dubins curve from a state to the farthest later one of the run that it
        reaches (tried from the far end, SHORTCUT_TRIES at most): the lattice's alternating
        arcs become straight lines and full turns, never longer (a Dubins curve is the
        shortest path of the taut person between two poses)."""
        poses = [self.pose(c) for c in chain]
        taut = [c[4] in (_TAUT, _SHOT, _LEAP) for c in chain]
        out = []
        i = 0
        while i < len(chain) - 1:
            j = i + 1
            if taut[j]:
                end = j
                while end + 1 < len(chain) and taut[end + 1]:
                    end += 1
                for far in range(end, max(i + 1, end - SHORTCUT_TRIES), -1):
                    if far > i + 1 and self.m.dubins_clear((*poses[i], self.l0), poses[far]):
                        j = far
                        break
            if j > i + 1 or chain[j][4] in (_SHOT, _LEAP):
                shot = (*poses[j][:2], chain[j][2], i, _SHOT, poses[j])
                out.append((poses[i], poses[j], shot))
            else:
                out.append((poses[i], poses[j], chain[j]))
            i = j
        return out

    def result(self, states: list, index: int, expansions: int, note: str) -> SearchResult:
        chain = []
        while index >= 0:
            chain.append(states[index])
            index = states[index][3]
        chain.reverse()
        spacing = self.cfg.waypoint_spacing
        samples: list[tuple] = []
        final_q = None
        for a, b, cur in self.smoothed(chain):
            kind, data = cur[4], cur[5]
            if kind == _SHOT:
                samples += self.m.expand_dubins((*a, self.l0), (*b, self.l0), spacing)
            elif kind == _TAUT:
                _, kappa, length = self.primitives[data]
                n = max(1, math.ceil(length * self.m.sweep / spacing))
                for i in range(n):
                    x, y, h = arc_pose(*a, kappa, i / n * length)
                    samples.append((*self.robot(x, y, h), x, y, TAUT))
            else:  # a slack repositioning (or the final one): the person stands
                corners = data[3]
                for r0, r1 in itertools.pairwise(corners):
                    samples += self.m.expand_robot_move(cur[0], cur[1], r0, r1, spacing)
        end = chain[-1]
        if end[4] == _SHOT:
            robot = self.robot(end[0], end[1], end[5][2])
            mode = TAUT
        elif end[4] == _FINAL:
            robot = end[5][1]
            mode = SLACK
        else:
            robot = self.robot(end[0], end[1], self.psi(end[2]))
            mode = TAUT if end[4] != _REPOSITION else SLACK
        samples.append((robot[0], robot[1], end[0], end[1], mode))
        if end[4] in (_SHOT, _FINAL) and self.final.psi is not None:
            final_q = np.array([robot[0], robot[1], self.final.psi, 0.0, math.dist(robot, end[:2])])
        return SearchResult(samples, final_q, note, expansions)

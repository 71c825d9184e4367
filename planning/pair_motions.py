"""The robot-leash-person pair's exact motions between planner vertices (architecture §3
and §4), shared by the lattice search and the OMPL planner. A vertex is v = (x_h, y_h, psi, l): the
person's position, the leash direction psi = theta - phi and the robot-person distance (robot at
x_h + l e_l); l >= l0 means taut.

- taut: the person walks along the leash toward the robot, so the leash points along the
  person's velocity and the robot sits l0 ahead on the person's path tangent. A robot velocity
  at angle beta to the leash bends the person's path with curvature tan(beta) / l0; with the
  guiding limit |beta| <= max_pull_angle the taut person moves like a Dubins car of radius
  l0 / tan(max_pull_angle) (`turn_radius`), the robot on its offset: the person cuts corners.
- slack: the person stands still and the robot walks freely inside the leash disk
  (l >= the model's min_leash): `reposition` moves it straight, or tucked in toward the person
  to come round a jamb, as a guide dog steps back to its handler.
Validity is planning/footprint.py's (robot disk, person disk, leash segment, sphere-traced along
every motion). A real person holds the leash with a compliant arm: under the pull's tension F
they trail `person_stretch` = F / k beyond l0, and a person trailing l0 + delta behind a robot
on a turn walks a tighter circle than the model's (`turn_inset`). Taut turns therefore keep that
much more room for the person; straight pulls, where trailing changes nothing sideways, do not.
Samples are (robot x, robot y, person x, person y, mode of the motion leaving the sample), the
input of `planning.global_planner.to_waypoints`.
"""

from __future__ import annotations

import itertools
import math

from domain.model import SLACK, TAUT, ModelParams
from domain.se2 import wrap_angle
from planning.footprint import Footprint

DUBINS, REPOSITION_PULL = 1, 2  # edge kinds of `PairMotions.edge_kind` (0: blocked)
TUCK = 0.1  # how far beyond min_leash a tucked-in slack robot passes its person [m]


def turn_radius(params: ModelParams, max_pull_angle: float) -> float:
    """The taut person's smallest turning radius [m]: l0 / tan(max_pull_angle)."""
    return params.leash_length / math.tan(max_pull_angle)


def person_stretch(params: ModelParams, speed: float, stiffness: float) -> float:
    """How far beyond l0 a person pulled at `speed` trails [m]: the top of the model's tension
    band there, beta1 speed + beta2 + sigma, over the leash-and-arm stiffness [N/m] (inf: an
    inextensible leash and arm, 0)."""
    if stiffness <= 0.0:
        raise ValueError("stiffness must be positive")
    return max(0.0, params.beta1 * speed + params.beta2 + params.sigma) / stiffness


def turn_inset(radius: float, l0: float, stretch: float) -> float:
    """How much further inside a turn of radius `radius` [m] (the model's person path, the
    robot l0 ahead on its tangent) a person trailing l0 + stretch walks, in the steady state
    (the leash tangent to both circles, so r_person^2 + ell^2 = r_robot^2): an upper bound on
    an arc, which a follower approaches from outside [m]."""
    if stretch <= 0.0:
        return 0.0
    inner = radius * radius - 2.0 * l0 * stretch - stretch * stretch
    return radius - math.sqrt(max(inner, 0.0))


class PairMotions:
    """The pair's motions between vertices v = (x_h, y_h, psi, l): validity and expansion into
    samples. A vertex with l >= l0 is taut (the robot at l0); `dubins` is the OMPL Dubins space
    of the taut person's motion."""

    def __init__(
        self,
        fp: Footprint,
        params: ModelParams,
        max_pull_angle: float,
        taut_only: bool,
        dubins,
        stretch: float = 0.0,  # person_stretch: how far beyond l0 the pulled person trails [m]
    ) -> None:
        self.fp = fp
        self.stretch = stretch
        # The Dubins curves turn at the tightest radius: the inset of every turning sample.
        radius = turn_radius(params, max_pull_angle)
        self.dubins_inset = turn_inset(radius, params.leash_length, stretch)
        self.l0 = params.leash_length
        self.min_leash = params.min_leash
        self.taut_only = taut_only
        self.dubins = dubins
        # Any point of the taut pair moves at most this much per unit of person path.
        self.sweep = 1.0 + math.tan(max_pull_angle)
        self._d0, self._d1 = dubins.allocState(), dubins.allocState()
        self._tmp = dubins.allocState()

    def robot(self, v) -> tuple[float, float]:
        ell = min(v[3], self.l0)
        return v[0] + ell * math.cos(v[2]), v[1] + ell * math.sin(v[2])

    def is_taut(self, v) -> bool:
        return v[3] >= self.l0 - 1e-9

    # --- validity ---------------------------------------------------------------------
    def pose_slack(self, px: float, py: float, psi: float, ell: float, inset: float = 0.0) -> float:
        """min clearance slack of the pair's footprints [m], the person's `inset` [m] tighter
        (a taut turn: `turn_inset`)."""
        ell = min(ell, self.l0)
        return self.fp.pair_slack(px, py, px + ell * math.cos(psi), py + ell * math.sin(psi), inset)

    def arc_inset(self, kappa: float) -> float:
        """The person's inset on a taut arc of curvature kappa [1/m] (0 when straight) [m]."""
        if kappa == 0.0 or self.stretch <= 0.0:
            return 0.0
        return turn_inset(1.0 / abs(kappa), self.l0, self.stretch)

    def state_valid(self, s) -> bool:
        return self.pose_slack(s[0], s[1], s[2], s[3]) >= 0.0

    def edge_kind(self, a, b) -> int:
        """DUBINS when both ends are taut and the taut Dubins edge is clear, else
        REPOSITION_PULL when that is clear (and slack is allowed), else 0."""
        if self.is_taut(a) and self.is_taut(b) and self.dubins_clear(a, b):
            return DUBINS
        if self.taut_only:
            return 0
        return 0 if self.reposition_pull(a, b) is None else REPOSITION_PULL

    def dubins_length(self, a, b) -> float:
        """The taut person's shortest path a -> b [m] (and the Dubins states set to a, b)."""
        for state, v in ((self._d0, a), (self._d1, b)):
            state.setX(v[0])
            state.setY(v[1])
            state.setYaw(v[2])
        return self.dubins.distance(self._d0, self._d1)

    def dubins_clear(self, a, b) -> bool:
        length = self.dubins_length(a, b)
        if length < 1e-9:
            return self.pose_slack(a[0], a[1], a[2], self.l0) >= 0.0
        tmp, fp = self._tmp, self.fp
        t = 0.0
        yaw = a[2]
        while True:
            self.dubins.interpolate(self._d0, self._d1, t / length, tmp)
            # A sample whose heading changed since the last one is on (the end of) a turn.
            turned = abs(wrap_angle(tmp.getYaw() - yaw)) > 1e-6
            yaw = tmp.getYaw()
            inset = self.dubins_inset if turned else 0.0
            slack = self.pose_slack(tmp.getX(), tmp.getY(), yaw, self.l0, inset)
            if slack < 0.0:
                return False
            if t >= length:
                return True
            t = min(t + max(slack + 0.5 * fp.step, fp.step) / self.sweep, length)

    def robot_move_clear(self, px: float, py: float, r0, r1, *, leash: bool = True) -> bool:
        """The robot walks straight r0 -> r1 while the person stands at (px, py): the robot's
        path, the leash swept over it (unless not `leash`), and l >= min_leash, or l >= where
        it starts when that is nearer (tracking error, a person who stepped up: it steps back,
        never nearer; l <= l0 holds: the disk is convex)."""
        fp = self.fp
        dx, dy = r1[0] - r0[0], r1[1] - r0[1]
        length = math.hypot(dx, dy)
        if length < 1e-9:
            return True
        # Closest approach of the robot to the person along the move.
        t_star = min(max(((px - r0[0]) * dx + (py - r0[1]) * dy) / (length * length), 0.0), 1.0)
        nearest = min(self.min_leash, math.hypot(r0[0] - px, r0[1] - py) - 1e-9)
        if math.hypot(r0[0] + t_star * dx - px, r0[1] + t_star * dy - py) < nearest:
            return False
        if fp.segment_slack(r0[0], r0[1], r1[0], r1[1], fp.robot_threshold) < 0.0:
            return False
        if not leash:
            return True
        t = 0.0
        while True:
            slack = fp.leash_slack(px, py, r0[0] + t * dx / length, r0[1] + t * dy / length)
            if slack < 0.0:
                return False
            if t >= length:
                return True
            t = min(t + max(slack + 0.5 * fp.step, fp.step), length)

    def pull_clear(self, a, b, d: float) -> bool:
        """Straight taut pull of the person a -> b, the robot l0 ahead along d: the person's
        path, the robot's path, and the leash (all on one line)."""
        fp, l0 = self.fp, self.l0
        ex, ey = l0 * math.cos(d), l0 * math.sin(d)
        return (
            fp.segment_slack(a[0], a[1], b[0], b[1], fp.person_threshold, person=True) >= 0.0
            and fp.segment_slack(a[0] + ex, a[1] + ey, b[0] + ex, b[1] + ey, fp.robot_threshold)
            >= 0.0
            and fp.segment_slack(a[0], a[1], b[0] + ex, b[1] + ey, fp.leash_threshold) >= 0.0
        )

    def reposition(self, px: float, py: float, r0, r1, *, draped: bool = False) -> list | None:
        """The slack robot's corners from r0 to r1 around the person standing at (px, py):
        straight when that is clear, else tucked in: via the point TUCK beyond min_leash from
        the person on the bisector (a guide dog stepping back to its handler to come round
        a jamb); None when neither is clear. `draped`: the walk starts with the slack leash
        round a corner (its line blocked), so only the robot's path is checked, and the
        leash's line where the walk ends."""
        if draped and self.fp.leash_slack(px, py, r1[0], r1[1]) < 0.0:
            return None
        leash = not draped
        if self.robot_move_clear(px, py, r0, r1, leash=leash):
            return [r0, r1]
        a0 = math.atan2(r0[1] - py, r0[0] - px)
        mid = a0 + 0.5 * wrap_angle(math.atan2(r1[1] - py, r1[0] - px) - a0)
        ell = self.min_leash + TUCK
        m = (px + ell * math.cos(mid), py + ell * math.sin(mid))
        if self.robot_move_clear(px, py, r0, m, leash=leash) and self.robot_move_clear(
            px, py, m, r1, leash=leash
        ):
            return [r0, m, r1]
        return None

    def reposition_pull(self, a, b) -> list | None:
        """The motion a -> b as [(person position at its start, robot corners, mode), ...]: a
        slack robot move to the pull start, a straight taut pull, a slack move to b; None when
        blocked."""
        ra, rb = self.robot(a), self.robot(b)
        if math.hypot(b[0] - a[0], b[1] - a[1]) < 1e-9:
            corners = self.reposition(a[0], a[1], ra, rb)
            return None if corners is None else [((a[0], a[1]), corners, SLACK)]
        d = math.atan2(b[1] - a[1], b[0] - a[0])
        ex, ey = self.l0 * math.cos(d), self.l0 * math.sin(d)
        ta, tb = (a[0] + ex, a[1] + ey), (b[0] + ex, b[1] + ey)
        # Cheapest tests first: most candidate edges fail, usually at the pull.
        if self.fp.robot_slack(*ta) < 0.0 or self.fp.robot_slack(*tb) < 0.0:
            return None
        if not self.pull_clear(a, b, d):
            return None
        first = self.reposition(a[0], a[1], ra, ta)
        last = None if first is None else self.reposition(b[0], b[1], tb, rb)
        if last is None:
            return None
        return [
            ((a[0], a[1]), first, SLACK),
            ((a[0], a[1]), [ta, tb], TAUT),
            ((b[0], b[1]), last, SLACK),
        ]

    # --- expansion into samples --------------------------------------------------------
    # A sample is (robot x, robot y, person x, person y, mode of the motion leaving it).
    def expand(self, a, b, kind: int, spacing: float) -> list[tuple]:
        if kind == DUBINS:
            return self.expand_dubins(a, b, spacing)
        out = []
        for person, corners, mode in self.reposition_pull(a, b) or []:
            if mode == TAUT:  # the person follows the robot's straight pull l0 behind it
                (r0x, r0y), (r1x, r1y) = corners
                n = max(1, math.ceil(math.hypot(r1x - r0x, r1y - r0y) / spacing))
                for i in range(n):
                    dx, dy = i / n * (r1x - r0x), i / n * (r1y - r0y)
                    out.append((r0x + dx, r0y + dy, person[0] + dx, person[1] + dy, TAUT))
                continue
            for r0, r1 in itertools.pairwise(corners):
                out += self.expand_robot_move(person[0], person[1], r0, r1, spacing)
        return out

    def expand_dubins(self, a, b, spacing: float) -> list[tuple]:
        length = self.dubins_length(a, b)
        n = max(1, math.ceil(length * self.sweep / spacing))
        out = []
        for i in range(n):
            self.dubins.interpolate(self._d0, self._d1, i / n, self._tmp)
            px, py, psi = self._tmp.getX(), self._tmp.getY(), self._tmp.getYaw()
            out.append((px + self.l0 * math.cos(psi), py + self.l0 * math.sin(psi), px, py, TAUT))
        return out

    def expand_robot_move(self, px, py, r0, r1, spacing: float) -> list[tuple]:
        n = math.ceil(math.hypot(r1[0] - r0[0], r1[1] - r0[1]) / spacing)
        return [
            (r0[0] + i / n * (r1[0] - r0[0]), r0[1] + i / n * (r1[1] - r0[1]), px, py, SLACK)
            for i in range(n)
        ]

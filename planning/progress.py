"""Progress of the guided person along the global plan, and the record of recoveries.

A pair can stall without any failure being reported: the local MPC keeps producing feasible
plans that toggle taut/slack in front of a doorway, or chase a look-ahead point into a corner.
Nav2 treats this with a progress checker and recovery behaviours that are first-class, logged
actions; so does the planning node: `ProgressMonitor` says when the person has advanced less
than `min_advance_m` along the plan within `window_s`, and each recovery the node then takes is
a `Recovery` (time, kind, reason) that the heartbeat reports and metrics.json counts.

Progress is the furthest arc length along the plan's person path the person has reached (a
pair going back and forth makes none). The person is projected onto the path near that point
only, so a path that folds back on itself is not short-cut. A plan replaced for an ordinary
reason (the pair strayed from it) continues the window, with the progress made on each plan
added up, so that a pair replanning again and again in one place is still seen to stall; a
recovery starts a fresh window.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import asdict, dataclass

import numpy as np

from planning.config import ProgressConfig


@dataclass(frozen=True)
class Recovery:
    """One recovery action of the planning node, as the heartbeat and metrics.json show it."""

    t: float  # mission clock when it was taken [s]
    kind: str  # "replan" (from the current state) or "avoid" (mark the blocked place)
    reason: str

    def as_dict(self) -> dict:
        return asdict(self)


class ProgressMonitor:
    """Feed it the person's position over time; `stalled` says when progress stopped."""

    def __init__(self, cfg: ProgressConfig) -> None:
        self.cfg = cfg
        self._points = np.zeros((0, 2))
        self._s = np.zeros(0)  # arc length at each point [m]
        # (t, progress summed over the plans of the window) over the window
        self._history: deque[tuple[float, float]] = deque()
        self._base = 0.0  # progress made on earlier plans of the window [m]
        self.best = 0.0  # furthest arc length reached on the current plan [m]

    def reset(self, person_path: np.ndarray, *, keep_window: bool = False) -> None:
        """Follow a new plan, given as its (N, 2) person positions; `keep_window` continues the
        current window (the plan was replaced, the attempt goes on) instead of starting one."""
        pts = np.asarray(person_path, dtype=float).reshape(-1, 2)
        self._points = pts
        seg = np.hypot(*np.diff(pts, axis=0).T) if len(pts) > 1 else np.zeros(0)
        self._s = np.concatenate([[0.0], np.cumsum(seg)])
        if keep_window and self._history:
            self._base = self._history[-1][1]
        else:
            self._history.clear()
            self._base = 0.0
        self.best = 0.0

    def restart_window(self) -> None:
        """Start a fresh window on the plan followed (a recovery was taken: its own attempt,
        even when its replan fails and a later retry's plan continues the window)."""
        self._history.clear()
        self._base = 0.0

    @property
    def length(self) -> float:
        """Arc length of the plan's person path [m]."""
        return float(self._s[-1]) if self._s.size else 0.0

    def project(self, xy: tuple[float, float]) -> float:
        """Arc length of the point of the path nearest to xy, searched from `back_m` behind
        the progress so far to `ahead_m` beyond it [m]."""
        pts, s = self._points, self._s
        if len(pts) < 2:
            return 0.0
        # Segments i0 .. i1-1 (segment i joins points i and i+1) cover the search range.
        i0 = max(int(np.searchsorted(s, self.best - self.cfg.back_m, side="right")) - 1, 0)
        i1 = min(
            int(np.searchsorted(s, self.best + self.cfg.ahead_m, side="left")) + 1, len(pts) - 1
        )
        a = pts[i0:i1]
        d = pts[i0 + 1 : i1 + 1] - a
        len2 = np.einsum("ij,ij->i", d, d)
        p = np.asarray(xy, dtype=float) - a
        u = np.clip(np.einsum("ij,ij->i", p, d) / np.where(len2 > 0, len2, 1.0), 0.0, 1.0)
        dist = np.hypot(*(p - u[:, None] * d).T)
        k = int(np.argmin(dist))
        return float(s[i0 + k] + u[k] * math.sqrt(len2[k]))

    def update(self, t: float, xy: tuple[float, float]) -> None:
        """Record the person at xy at time t [s]."""
        self.best = max(self.best, self.project(xy))
        self._history.append((t, self._base + self.best))
        # Keep one sample at or before t - window: the progress "window_s ago".
        while len(self._history) > 1 and self._history[1][0] <= t - self.cfg.window_s:
            self._history.popleft()

    def advance_in_window(self, window_s: float | None = None) -> float | None:
        """Progress over the last `window_s` (default: the configured window, the longest kept)
        [m], summed over the plans followed in it; None until that much time was observed."""
        window = self.cfg.window_s if window_s is None else min(window_s, self.cfg.window_s)
        if not self._history:
            return None
        t1, b1 = self._history[-1]
        # the newest sample at or before t1 - window: the progress "window ago"
        old = [(t, b) for t, b in self._history if t <= t1 - window + 1e-9]
        return b1 - old[-1][1] if old else None

    def stalled(self, window_s: float | None = None) -> bool:
        """Less than `min_advance_m` along the plan in the last `window_s` (default: the
        configured window). At the plan's end too: the monitor is asked only while the goal is
        not reached, and a person standing level with the end but beside it (the robot on its
        final pose, the person pulled there on a cut corner) is no nearer to arriving by
        waiting."""
        advance = self.advance_in_window(window_s)
        return advance is not None and advance < self.cfg.min_advance_m

    def point_ahead(self, xy: tuple[float, float], distance: float) -> tuple[float, float]:
        """The first point of the plan's person path beyond the progress so far that lies
        `distance` or more from xy, straight-line (the path's end when none does): where a pair
        standing at xy is trying to go. Straight-line, because a person waiting while the robot
        repositions stays put for metres of the plan."""
        s = np.linspace(self.best, self.length, max(2, int((self.length - self.best) / 0.05) + 1))
        x = np.interp(s, self._s, self._points[:, 0])
        y = np.interp(s, self._s, self._points[:, 1])
        far = np.flatnonzero(np.hypot(x - xy[0], y - xy[1]) >= distance)
        k = int(far[0]) if far.size else len(s) - 1
        return float(x[k]), float(y[k])

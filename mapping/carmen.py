"""CARMEN `.clf` / `.clf.bz2` laser logs and the Kümmerle et al. (2009) relations metric, for
the real-data check of the mapping pipeline (issue 4; formats in ../shared/data/real/README.md).

- `load_clf` reads `FLASER` lines: `FLASER n r_1..r_n x y theta odom_x odom_y odom_theta
  ipc_timestamp ipc_hostname logger_timestamp`, the beams spanning -90..+90 deg evenly.
- `load_relations` reads `t1 t2 dx dy dz roll pitch yaw` (t = a FLASER ipc_timestamp).
- `relations_error`: for each relation, δ_est = pose(t1)⁻¹ ∘ pose(t2) and the error
  δ_ref⁻¹ ∘ δ_est; mean and standard deviation of its translation norm [m] and |rotation| [rad]
  ("On measuring the accuracy of SLAM algorithms", Autonomous Robots 27, 2009).
"""

from __future__ import annotations

import bz2
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from domain.se2 import compose, inverse
from runtime.cli import UserError

# Intel/Freiburg logs write 81.83 (SICK's "no return"); anything this far is not a wall.
NO_RETURN_RANGE = 80.0  # [m]


@dataclass(frozen=True)
class LaserLog:
    """Laser scans of a log, one row per scan."""

    times: np.ndarray  # (N,) ipc_timestamp [s]
    ranges: list[np.ndarray]  # N arrays of ranges [m] (0 = no return)
    angle_min: np.ndarray  # (N,) [rad]
    angle_increment: np.ndarray  # (N,) [rad]
    odometry: np.ndarray  # (N, 3) odometry pose at each scan [m, m, rad]
    skipped_lines: int  # malformed lines ignored while reading

    def __len__(self) -> int:
        return len(self.times)


@dataclass(frozen=True)
class Relations:
    t1: np.ndarray  # (M,) [s]
    t2: np.ndarray  # (M,) [s]
    delta: np.ndarray  # (M, 3) reference pose(t1)⁻¹ ∘ pose(t2) [m, m, rad]


def _open_text(path: Path):
    try:
        if path.suffix == ".bz2":
            return bz2.open(path, "rt")
        return path.open("rt")
    except OSError as exc:
        raise UserError(f"{path}: cannot read: {exc.strerror or exc}") from None


def load_clf(path: str | Path, *, max_scans: int | None = None) -> LaserLog:
    """Read the FLASER scans of a CARMEN log (up to `max_scans`); malformed lines are counted
    and skipped; a file without any FLASER line is a UserError."""
    path = Path(path)
    times, ranges, amin, ainc, odom = [], [], [], [], []
    skipped = 0
    with _open_text(path) as f:
        try:
            for line in f:
                if not line.startswith("FLASER "):
                    continue
                parts = line.split()
                try:
                    n = int(parts[1])
                    r = np.array(parts[2 : 2 + n], dtype=np.float64)
                    tail = [float(v) for v in parts[2 + n : 2 + n + 7]]
                except (ValueError, IndexError):
                    skipped += 1
                    continue
                if n < 2 or r.size != n or len(tail) != 7 or not np.all(np.isfinite(tail)):
                    skipped += 1
                    continue
                r[~np.isfinite(r) | (r >= NO_RETURN_RANGE)] = 0.0
                ranges.append(r)
                amin.append(-math.pi / 2)
                ainc.append(math.pi / (n - 1))
                odom.append(tail[3:6])
                times.append(tail[6])
                if max_scans is not None and len(times) >= max_scans:
                    break
        except (OSError, EOFError, UnicodeDecodeError) as exc:
            raise UserError(f"{path}: not a readable CARMEN log: {exc}") from None
    if not times:
        raise UserError(f"{path}: no FLASER lines (is it a CARMEN .clf log?)")
    return LaserLog(
        np.asarray(times),
        ranges,
        np.asarray(amin),
        np.asarray(ainc),
        np.asarray(odom, dtype=np.float64).reshape(-1, 3),
        skipped,
    )


def load_relations(path: str | Path) -> Relations:
    path = Path(path)
    rows = []
    with _open_text(path) as f:
        try:
            for k, line in enumerate(f, 1):
                parts = line.split()
                if not parts or parts[0].startswith("#"):
                    continue
                try:
                    v = [float(p) for p in parts[:8]]
                except ValueError:
                    raise UserError(f"{path}:{k}: not a relation line") from None
                if len(v) != 8:
                    raise UserError(f"{path}:{k}: expected 8 numbers, got {len(v)}")
                rows.append((v[0], v[1], v[2], v[3], v[7]))
        except UnicodeDecodeError as exc:
            raise UserError(f"{path}: not a text relations file: {exc}") from None
    if not rows:
        raise UserError(f"{path}: no relations")
    a = np.asarray(rows)
    return Relations(a[:, 0], a[:, 1], a[:, 2:5])


def _key(t: float) -> int:
    return round(t * 1e6)  # timestamps are printed with microseconds


def relations_error(times: np.ndarray, poses: np.ndarray, relations: Relations) -> dict:
    """Kümmerle et al. 2009 metric of a trajectory (`poses` (N, 3) at `times` (N,) [s]) over
    the relations whose both ends are in the trajectory; also how many were used."""
    index = {_key(t): i for i, t in enumerate(times)}
    trans, rot = [], []
    for t1, t2, ref in zip(relations.t1, relations.t2, relations.delta, strict=True):
        i, j = index.get(_key(t1)), index.get(_key(t2))
        if i is None or j is None:
            continue
        est = compose(inverse(tuple(poses[i])), tuple(poses[j]))
        err = compose(inverse(tuple(ref)), est)
        trans.append(math.hypot(err[0], err[1]))
        rot.append(abs(err[2]))
    if not trans:
        return {"relations_used": 0, "relations_total": len(relations.t1)}
    t, r = np.asarray(trans), np.asarray(rot)
    return {
        "relations_used": len(t),
        "relations_total": len(relations.t1),
        "trans_mean_m": float(t.mean()),
        "trans_std_m": float(t.std()),
        "rot_mean_deg": float(np.degrees(r).mean()),
        "rot_std_deg": float(np.degrees(r).std()),
    }

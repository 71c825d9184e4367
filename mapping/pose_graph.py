"""SE(2) pose-graph optimisation for mapping with loop closures (graph SLAM; Grisetti et al.,
"A tutorial on graph-based SLAM", 2010): nodes are keyframe poses, edges relative-pose
measurements with information matrices; sparse Gauss-Newton on the stacked edge errors
e_ij = t2v(Z_ij⁻¹ (X_i⁻¹ X_j)), vectorised over edges and solved with SuperLU.

Loop-closure edges sit behind a Cauchy kernel (iteratively reweighted) so a wrong closure is
down-weighted instead of bending the whole map: measured on a 40-node square loop with one
closure 5 m off, a Huber kernel (constant pull) left 2.9 m of error, Cauchy 0.08 m.

The kernel cannot tell a wrong closure from a right one that corrects a long loop's drift:
both start far off, both get almost no weight, both are switched off. A closure is therefore
judged with the ones it came with, as RRR does (Latif et al., "Robust loop closing over time
for pose graph SLAM", 2013): closures from one place to one older place (one anchor, nodes
close together) form a cluster, and a switched-off cluster of at least `min_cluster` is tried
at full weight; it is kept when every one of its closures, and every closure kept before,
then fits (chi2 below the threshold). On MIT CSAIL six closures agreeing on a 1.5 m
correction after an 80 m loop had all been switched off, and a corridor was mapped twice.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy import sparse
from scipy.sparse.linalg import spsolve

from domain.se2 import wrap_angle


class PoseGraph:
    def __init__(self, min_cluster: int = 3, cluster_gap: int = 10) -> None:
        """`min_cluster`: closures a switched-off cluster needs to be tried at full weight;
        `cluster_gap`: the most nodes between neighbouring closures of one cluster."""
        self.min_cluster = min_cluster
        self.cluster_gap = cluster_gap
        self.poses = np.zeros((0, 3))
        self._i: list[int] = []
        self._j: list[int] = []
        self._z: list[tuple[float, float, float]] = []
        self._info: list[np.ndarray] = []
        self._robust: list[bool] = []
        self._off: set[int] = set()  # robust edges switched off as inconsistent
        self._tried: set[frozenset[int]] = set()  # switched-off clusters tried at full weight

    def add_node(self, pose: tuple[float, float, float]) -> int:
        self.poses = np.vstack((self.poses, np.asarray(pose, dtype=np.float64)[None]))
        return len(self.poses) - 1

    def add_edge(
        self,
        i: int,
        j: int,
        z: tuple[float, float, float],
        information: np.ndarray,
        *,
        robust: bool = False,
    ) -> None:
        """Measurement z = X_i⁻¹ X_j with a 3x3 information matrix; `robust` edges (loop
        closures) get the Cauchy kernel."""
        self._i.append(i)
        self._j.append(j)
        self._z.append(z)
        self._info.append(np.asarray(information, dtype=np.float64))
        self._robust.append(robust)

    @property
    def num_edges(self) -> int:
        return len(self._i)

    def drop_outliers(self, chi2_threshold: float) -> int:
        """Switch off every robust edge whose weighted squared error at the current poses
        exceeds `chi2_threshold` (a closure the rest of the graph contradicts); returns how
        many were switched off now."""
        robust = np.asarray(self._robust, dtype=bool)
        robust[list(self._off)] = False
        if not robust.any():
            return 0
        bad = np.flatnonzero(robust & (self.edge_chi2() > chi2_threshold)).tolist()
        self._off.update(bad)
        return len(bad)

    def _errors(self, x: np.ndarray, i, j, z):
        ti, tj = x[i, :2], x[j, :2]
        ci, si = np.cos(x[i, 2]), np.sin(x[i, 2])
        cz, sz = np.cos(z[:, 2]), np.sin(z[:, 2])
        d = tj - ti
        # Riᵀ d, then Rzᵀ (Riᵀ d - tz)
        lx = ci * d[:, 0] + si * d[:, 1] - z[:, 0]
        ly = -si * d[:, 0] + ci * d[:, 1] - z[:, 1]
        ex = cz * lx + sz * ly
        ey = -sz * lx + cz * ly
        eth = wrap_angle(x[j, 2] - x[i, 2] - z[:, 2])
        return np.column_stack((ex, ey, eth)), (ci, si, cz, sz, d)

    @property
    def dropped_edges(self) -> list[int]:
        """Robust edges (by insertion order) switched off as contradicted by the graph."""
        return sorted(self._off)

    def optimize(
        self,
        iterations: int = 10,
        kernel: float = 3.0,
        outlier_chi2: float | None = None,
    ) -> float:
        """Gauss-Newton with node 0 held fixed; returns the final total weighted chi2.

        With `outlier_chi2`, the robust edges the result contradicts are then switched off
        (`drop_outliers`) and the graph optimised again without them: the kernel only weakens
        a wrong closure, and false closures that agree with each other still pull together
        (measured on a 40-node square loop, closures 1 m off: one left 0.12 m of error with the
        kernel alone, 0.08 m after dropping; two 0.71 m and 0.16 m)."""
        chi2 = self._gauss_newton(iterations, kernel)
        if outlier_chi2 is not None and self.drop_outliers(outlier_chi2):
            chi2 = self._gauss_newton(iterations, kernel)
        if outlier_chi2 is not None and self.restore_clusters(iterations, kernel, outlier_chi2):
            chi2 = self._gauss_newton(iterations, kernel)
        return chi2

    def clusters(self) -> list[list[int]]:
        """The switched-off robust edges in clusters: one anchor node i, and nodes j each
        within `cluster_gap` of the cluster's last; largest first."""
        by_anchor: dict[int, list[int]] = {}
        for e in sorted(self._off, key=lambda e: (self._i[e], self._j[e])):
            by_anchor.setdefault(self._i[e], []).append(e)
        out: list[list[int]] = []
        for edges in by_anchor.values():
            run = [edges[0]]
            for e in edges[1:]:
                if self._j[e] - self._j[run[-1]] <= self.cluster_gap:
                    run.append(e)
                else:
                    out.append(run)
                    run = [e]
            out.append(run)
        return sorted(out, key=len, reverse=True)

    def restore_clusters(self, iterations: int, kernel: float, chi2_threshold: float) -> int:
        """Try each switched-off cluster of `min_cluster` or more closures (not tried before
        as it is) at full weight. It comes back when it then fits and the closures on before
        all fit too, or all but fewer than it has (those are switched off in its place: one
        closure against several that agree is the likelier wrong one); returns how many
        clusters came back."""
        restored = 0
        for cluster in self.clusters():
            key = frozenset(cluster)
            if len(cluster) < self.min_cluster or key in self._tried:
                continue
            self._tried.add(key)
            kept = [e for e, r in enumerate(self._robust) if r and e not in self._off]
            saved, saved_off = self.poses.copy(), set(self._off)
            self._off.difference_update(cluster)
            self._gauss_newton(iterations, kernel, full_weight=cluster)
            chi2 = self.edge_chi2()
            against = [e for e in kept if chi2[e] > chi2_threshold]
            if against and len(against) < len(cluster):
                self._off.update(against)
                self._gauss_newton(iterations, kernel, full_weight=cluster)
                chi2 = self.edge_chi2()
                kept = [e for e in kept if e not in self._off]
                against = [e for e in kept if chi2[e] > chi2_threshold]
            if not against and max(chi2[cluster]) <= chi2_threshold:
                restored += 1
            else:
                self.poses, self._off = saved, saved_off
        return restored

    def edge_chi2(self) -> np.ndarray:
        """Every edge's weighted squared error at the current poses."""
        e, _ = self._errors(
            self.poses, np.asarray(self._i), np.asarray(self._j), np.asarray(self._z)
        )
        return np.einsum("ea,eab,eb->e", e, np.asarray(self._info), e)

    def _gauss_newton(
        self, iterations: int, kernel: float, full_weight: Sequence[int] = ()
    ) -> float:
        """`full_weight`: robust edges optimised without the kernel (a cluster on trial)."""
        n = len(self.poses)
        if n < 2 or not self._i:
            return 0.0
        i = np.asarray(self._i)
        j = np.asarray(self._j)
        z = np.asarray(self._z)
        info = np.asarray(self._info)
        robust = np.asarray(self._robust)
        robust[list(full_weight)] = False
        on = np.ones(len(i))
        on[list(self._off)] = 0.0
        x = self.poses.copy()
        chi2_total = 0.0
        for _ in range(iterations):
            e, (ci, si, cz, sz, d) = self._errors(x, i, j, z)
            chi2 = np.einsum("ea,eab,eb->e", e, info, e)
            w = np.where(robust, 1.0 / (1.0 + chi2 / (kernel * kernel)), 1.0) * on
            chi2_total = float((w * chi2).sum())
            # Jacobians: B = d e / d x_j, A = d e / d x_i (translation block -Rzᵀ Riᵀ).
            m = np.zeros((len(e), 2, 2))  # Rzᵀ Riᵀ
            m[:, 0, 0] = cz * ci - sz * si
            m[:, 0, 1] = cz * si + sz * ci
            m[:, 1, 0] = -sz * ci - cz * si
            m[:, 1, 1] = -sz * si + cz * ci
            # d(Riᵀ d)/d theta_i = [-si dx + ci dy, -ci dx - si dy]
            dr = np.column_stack((-si * d[:, 0] + ci * d[:, 1], -ci * d[:, 0] - si * d[:, 1]))
            drz = np.column_stack((cz * dr[:, 0] + sz * dr[:, 1], -sz * dr[:, 0] + cz * dr[:, 1]))
            a = np.zeros((len(e), 3, 3))
            b = np.zeros((len(e), 3, 3))
            a[:, :2, :2] = -m
            a[:, :2, 2] = drz
            a[:, 2, 2] = -1.0
            b[:, :2, :2] = m
            b[:, 2, 2] = 1.0
            wi = info * w[:, None, None]
            at_w = np.transpose(a, (0, 2, 1)) @ wi
            bt_w = np.transpose(b, (0, 2, 1)) @ wi
            blocks = {
                (0, 0): at_w @ a,
                (0, 1): at_w @ b,
                (1, 0): bt_w @ a,
                (1, 1): bt_w @ b,
            }
            g = np.zeros((n, 3))
            np.add.at(g, i, np.einsum("eab,eb->ea", at_w, e))
            np.add.at(g, j, np.einsum("eab,eb->ea", bt_w, e))
            rows, cols, vals = [], [], []
            r3 = np.arange(3)
            for (p, q), blk in blocks.items():
                ri = (i if p == 0 else j)[:, None, None] * 3 + r3[None, :, None]
                cj = (i if q == 0 else j)[:, None, None] * 3 + r3[None, None, :]
                rows.append(np.broadcast_to(ri, blk.shape).ravel())
                cols.append(np.broadcast_to(cj, blk.shape).ravel())
                vals.append(blk.ravel())
            # Node 0 is the map's origin: pin it with a stiff prior.
            rows.append(r3)
            cols.append(r3)
            vals.append(np.full(3, 1e9))
            h = sparse.csc_matrix(
                (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                shape=(3 * n, 3 * n),
            )
            dx = spsolve(h, -g.ravel()).reshape(n, 3)
            if not np.all(np.isfinite(dx)):
                break
            x += dx
            x[:, 2] = wrap_angle(x[:, 2])
            if np.abs(dx).max() < 1e-5:
                break
        self.poses = x
        return chi2_total

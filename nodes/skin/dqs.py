"""Dual quaternion skinning — Kavan, Collins, Žára & O'Sullivan, "Geometric skinning with
approximate dual quaternion blending" (ACM TOG 2008), the DLB blend of §4.

Each skinning matrix becomes a unit dual quaternion q̂_j = q_j + ε ½ (0, t_j) q_j; a vertex blends
b̂ = Σ w_j s_j q̂_j with signs s_j = sign(q_dom · q_j) relative to its dominant joint (antipodal
quaternions are the same rotation but would cancel), normalises by |b_0| and applies the rigid
motion. Unlike linear blending this never shrinks the surface under twist (no "candy wrapper").

Speed: the signs depend only on the pair (dominant joint, joint), so vertices are grouped by
dominant joint once; per frame each group is one (8×J)·(J×n) product with the J-vector of signs
folded into the joint quaternions. Rigid skinning matrices only: scale or shear are not
representable by a dual quaternion (scale would need a separate blend, Kavan §4.3).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from .lbs import dense_weights

__all__ = ["DualQuaternionSkinner", "matrices_to_dual_quaternions"]


def matrices_to_dual_quaternions(matrices: np.ndarray) -> np.ndarray:
    """(J,3,4)/(J,4,4) rigid matrices → (J,8) unit dual quaternions ``(w,x,y,z | w',x',y',z')``."""
    M = np.asarray(matrices, dtype=np.float64)
    q = Rotation.from_matrix(M[:, :3, :3]).as_quat(scalar_first=True)
    t = M[:, :3, 3]
    w, v = q[:, 0], q[:, 1:]
    dual = np.empty_like(q)
    dual[:, 0] = -0.5 * (t * v).sum(1)
    dual[:, 1:] = 0.5 * (w[:, None] * t + np.cross(t, v))
    return np.concatenate([q, dual], axis=1)


class DualQuaternionSkinner:
    """Precomputed DQS of one mesh: call with (J,3,4) or (J,4,4) rigid skinning matrices."""

    def __init__(self, rest_vertices: np.ndarray, indices: np.ndarray, weights: np.ndarray,
                 n_joints: int, rest_normals: np.ndarray | None = None) -> None:
        self.n_vertices = len(rest_vertices)
        self.n_joints = int(n_joints)
        WT = dense_weights(indices, weights, n_joints)                    # (J,V)
        dominant = WT.argmax(0)
        perm = np.argsort(dominant, kind="stable")
        self._inverse = np.empty_like(perm)
        self._inverse[perm] = np.arange(len(perm))
        self._WT = np.ascontiguousarray(WT[:, perm])
        d_sorted = dominant[perm]
        starts = np.searchsorted(d_sorted, np.arange(n_joints))
        ends = np.searchsorted(d_sorted, np.arange(n_joints), side="right")
        self._groups = [(j, a, b) for j, (a, b) in enumerate(zip(starts, ends)) if b > a]
        self._rest = np.ascontiguousarray(np.asarray(rest_vertices, dtype=np.float32)[perm].T)
        self._rest_n = (None if rest_normals is None
                        else np.ascontiguousarray(np.asarray(rest_normals, dtype=np.float32)[perm].T))

    def __call__(self, matrices: np.ndarray, normals: bool = False):
        """Deformed vertices (V,3) float32 — a new array every call — and, with ``normals``,
        unit vertex normals (V,3) float32 (else None)."""
        dq = matrices_to_dual_quaternions(matrices)
        signs = np.where(dq[:, :4] @ dq[:, :4].T < 0, -1.0, 1.0)           # (J,J)
        B = np.empty((8, self.n_vertices), dtype=np.float32)
        for j, a, b in self._groups:
            np.matmul((signs[j][:, None] * dq).astype(np.float32).T, self._WT[:, a:b], out=B[:, a:b])
        w0, x0, y0, z0, we, xe, ye, ze = B
        s = 2.0 / (w0 * w0 + x0 * x0 + y0 * y0 + z0 * z0)
        # translation 2·vec(b_ε b_0*) / |b_0|²
        tx = s * (w0 * xe - we * x0 + y0 * ze - z0 * ye)
        ty = s * (w0 * ye - we * y0 + z0 * xe - x0 * ze)
        tz = s * (w0 * ze - we * z0 + x0 * ye - y0 * xe)
        res = self._rotate(x0, y0, z0, w0, s, self._rest)
        res[0] += tx
        res[1] += ty
        res[2] += tz
        out = res.T[self._inverse]
        if not normals:
            return out, None
        if self._rest_n is None:
            raise ValueError("DualQuaternionSkinner was built without rest normals")
        return out, self._rotate(x0, y0, z0, w0, s, self._rest_n).T[self._inverse]

    @staticmethod
    def _rotate(x0, y0, z0, w0, s, P):
        """v + s · q_v × (q_v × v + w v): v rotated by the unnormalised quaternion (w, q_v), s = 2/|q|²."""
        px, py, pz = P
        cx = y0 * pz - z0 * py + w0 * px
        cy = z0 * px - x0 * pz + w0 * py
        cz = x0 * py - y0 * px + w0 * pz
        return np.stack([px + s * (y0 * cz - z0 * cy),
                         py + s * (z0 * cx - x0 * cz),
                         pz + s * (x0 * cy - y0 * cx)])

"""Dual quaternion skinning — Kavan, Collins, Žára & O'Sullivan, "Geometric skinning with
approximate dual quaternion blending" (ACM TOG 2008), the DLB blend of §4.

Each skinning matrix becomes a unit dual quaternion q̂_j = q_j + ε ½ (0, t_j) q_j; a vertex blends
b̂ = Σ w_j s_j q̂_j with signs s_j = sign(q_dom · q_j) relative to its dominant joint (antipodal
quaternions are the same rotation but would cancel), normalises by |b_0| and applies the rigid
motion. Unlike linear blending this never shrinks the surface under twist (no "candy wrapper").

Speed: one compiled pass over the vertices (numba), each blending its k influences — k·8
multiply-adds and ~40 flops to normalise and apply, in float64 registers — instead of dense
(8×J)·(J×V) products over mostly-zero weights: ≈ 0.3 ms for the 13k-vertex body against 1.8–4.5 ms
(``tests/benchmarks/bench_skin.py --speed``, 2 shared cores). The sign of each influence is taken against the
vertex's dominant joint (the largest weight), fixed at construction. Rigid skinning matrices
only: scale or shear are not representable by a dual quaternion (scale would need a separate
blend, Kavan §4.3).
"""

from __future__ import annotations

import math

import numpy as np

from .lbs import dense_weights

__all__ = ["DualQuaternionSkinner", "matrices_to_dual_quaternions"]


class _compiled:
    """A numba kernel compiled (or loaded from numba's cache) on its first call: importing numba
    costs ~0.5 s, and every ``depthpuppet launch`` imports this module to check the skin node's
    parameters before it starts anything."""

    def __init__(self, fn) -> None:
        self.fn, self.jit = fn, None

    def __call__(self, *args):
        if self.jit is None:
            from numba import njit
            self.jit = njit(cache=True, nogil=True)(self.fn)
        return self.jit(*args)


def matrices_to_dual_quaternions(matrices: np.ndarray) -> np.ndarray:
    """(J,3,4)/(J,4,4) rigid matrices → (J,8) unit dual quaternions ``(w,x,y,z | w',x',y',z')``."""
    M = np.ascontiguousarray(np.asarray(matrices, dtype=np.float64)[:, :3, :4])
    out = np.empty((len(M), 8))
    _dual_quaternions(M, out)
    return out


@_compiled
def _dual_quaternions(M, out):
    """Rotation → unit quaternion by Shepperd's method (the largest of w, x, y, z is found from the
    trace and the diagonal, the others from the off-diagonal sums and differences; Shepperd,
    "Quaternion from rotation matrix", J. Guidance and Control 1978), then the dual part
    ½ (0, t) q."""
    for j in range(M.shape[0]):
        m = M[j]
        tr = m[0, 0] + m[1, 1] + m[2, 2]
        if tr > 0.0:
            r = 2.0 * math.sqrt(tr + 1.0)
            w, x, y, z = 0.25 * r, (m[2, 1] - m[1, 2]) / r, (m[0, 2] - m[2, 0]) / r, (m[1, 0] - m[0, 1]) / r
        elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
            r = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
            w, x, y, z = (m[2, 1] - m[1, 2]) / r, 0.25 * r, (m[0, 1] + m[1, 0]) / r, (m[0, 2] + m[2, 0]) / r
        elif m[1, 1] > m[2, 2]:
            r = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
            w, x, y, z = (m[0, 2] - m[2, 0]) / r, (m[0, 1] + m[1, 0]) / r, 0.25 * r, (m[1, 2] + m[2, 1]) / r
        else:
            r = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
            w, x, y, z = (m[1, 0] - m[0, 1]) / r, (m[0, 2] + m[2, 0]) / r, (m[1, 2] + m[2, 1]) / r, 0.25 * r
        n = 1.0 / math.sqrt(w * w + x * x + y * y + z * z)  # float rounding in the matrix
        w, x, y, z = w * n, x * n, y * n, z * n
        tx, ty, tz = m[0, 3], m[1, 3], m[2, 3]
        out[j, 0], out[j, 1], out[j, 2], out[j, 3] = w, x, y, z
        out[j, 4] = -0.5 * (tx * x + ty * y + tz * z)
        out[j, 5] = 0.5 * (w * tx + ty * z - tz * y)
        out[j, 6] = 0.5 * (w * ty + tz * x - tx * z)
        out[j, 7] = 0.5 * (w * tz + tx * y - ty * x)


@_compiled
def _blend(dq, dominant, indices, weights, rest, rest_normals, out, out_normals):
    """DLB per vertex: b̂ = Σ w s q̂ (signs against the dominant joint), then the rigid motion of
    b̂/|b_0| applied to the rest position (and normal, when ``out_normals`` has rows)."""
    n_vertices, k = indices.shape
    with_normals = out_normals.shape[0] == n_vertices
    n_joints = dq.shape[0]
    sign = np.empty((n_joints, n_joints))  # antipodal quaternions would cancel: align to the dominant
    for a in range(n_joints):
        for b in range(n_joints):
            dot = dq[a, 0] * dq[b, 0] + dq[a, 1] * dq[b, 1] + dq[a, 2] * dq[b, 2] + dq[a, 3] * dq[b, 3]
            sign[a, b] = -1.0 if dot < 0.0 else 1.0
    for v in range(n_vertices):
        d = dominant[v]
        w0 = x0 = y0 = z0 = we = xe = ye = ze = 0.0
        for i in range(k):
            j = indices[v, i]
            w = weights[v, i] * sign[d, j]
            w0 += w * dq[j, 0]
            x0 += w * dq[j, 1]
            y0 += w * dq[j, 2]
            z0 += w * dq[j, 3]
            we += w * dq[j, 4]
            xe += w * dq[j, 5]
            ye += w * dq[j, 6]
            ze += w * dq[j, 7]
        s = 2.0 / (w0 * w0 + x0 * x0 + y0 * y0 + z0 * z0)
        # translation 2·vec(b_ε b_0*) / |b_0|²
        tx = s * (w0 * xe - we * x0 + y0 * ze - z0 * ye)
        ty = s * (w0 * ye - we * y0 + z0 * xe - x0 * ze)
        tz = s * (w0 * ze - we * z0 + x0 * ye - y0 * xe)
        # v + s · q_v × (q_v × v + w v): v rotated by the unnormalised quaternion (w, q_v)
        px, py, pz = rest[v, 0], rest[v, 1], rest[v, 2]
        cx = y0 * pz - z0 * py + w0 * px
        cy = z0 * px - x0 * pz + w0 * py
        cz = x0 * py - y0 * px + w0 * pz
        out[v, 0] = px + s * (y0 * cz - z0 * cy) + tx
        out[v, 1] = py + s * (z0 * cx - x0 * cz) + ty
        out[v, 2] = pz + s * (x0 * cy - y0 * cx) + tz
        if with_normals:
            px, py, pz = rest_normals[v, 0], rest_normals[v, 1], rest_normals[v, 2]
            cx = y0 * pz - z0 * py + w0 * px
            cy = z0 * px - x0 * pz + w0 * py
            cz = x0 * py - y0 * px + w0 * pz
            out_normals[v, 0] = px + s * (y0 * cz - z0 * cy)
            out_normals[v, 1] = py + s * (z0 * cx - x0 * cz)
            out_normals[v, 2] = pz + s * (x0 * cy - y0 * cx)


class DualQuaternionSkinner:
    """Precomputed DQS of one mesh: call with (J,3,4) or (J,4,4) rigid skinning matrices."""

    def __init__(self, rest_vertices: np.ndarray, indices: np.ndarray, weights: np.ndarray,
                 n_joints: int, rest_normals: np.ndarray | None = None) -> None:
        self.n_vertices = len(rest_vertices)
        self.n_joints = int(n_joints)
        indices = np.asarray(indices)
        if indices.ndim == 1:
            indices = indices[:, None]
        self._indices = np.ascontiguousarray(indices, dtype=np.int32)
        self._weights = np.ascontiguousarray(np.asarray(weights, dtype=np.float32).reshape(self._indices.shape))
        if self._indices.size and (self._indices.min() < 0 or self._indices.max() >= n_joints):
            raise ValueError(f"influence indices must lie in 0..{n_joints - 1}")
        # the dominant joint of the summed weights (an index may repeat among a vertex's influences)
        self._dominant = np.ascontiguousarray(
            dense_weights(self._indices, self._weights, n_joints).argmax(0), dtype=np.int32)
        self._rest = np.ascontiguousarray(rest_vertices, dtype=np.float32)
        self._rest_n = (None if rest_normals is None
                        else np.ascontiguousarray(rest_normals, dtype=np.float32))
        self._no_normals = np.empty((0, 3), dtype=np.float32)

    def __call__(self, matrices: np.ndarray, normals: bool = False):
        """Deformed vertices (V,3) float32 — a new array every call — and, with ``normals``,
        unit vertex normals (V,3) float32 (else None)."""
        if normals and self._rest_n is None:
            raise ValueError("DualQuaternionSkinner was built without rest normals")
        dq = matrices_to_dual_quaternions(matrices)
        out = np.empty((self.n_vertices, 3), dtype=np.float32)
        out_n = np.empty_like(out) if normals else self._no_normals
        _blend(dq, self._dominant, self._indices, self._weights, self._rest,
               self._rest_n if normals else self._no_normals, out, out_n)
        return out, (out_n if normals else None)

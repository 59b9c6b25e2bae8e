"""Linear blend skinning (Magnenat-Thalmann et al. 1988; "skeleton subspace deformation").

    v' = (Σ_j w_j M_j) v        with M_j = G_j(pose) · B_j⁻¹ the joint's skinning matrix

The blend of 3×4 matrices is one matrix product ``(12×J) · (J×V)`` of the stacked matrices with
the (dense, mostly zero) weight matrix — BLAS does it faster than any gather of the 4
influences — followed by 12 multiply-adds per vertex over contiguous float32 rows. Normals, when
asked for, are the rest normals through the blended 3×3 part, renormalised (the usual cheap
approximation of the inverse transpose, exact for rigid blends).
"""

from __future__ import annotations

import numpy as np

__all__ = ["LinearBlendSkinner", "dense_weights"]


def dense_weights(indices: np.ndarray, weights: np.ndarray, n_joints: int) -> np.ndarray:
    """(V,k) influence indices and weights → the dense (J,V) float32 weight matrix (transposed,
    so that each joint's row is contiguous)."""
    V = len(indices)
    W = np.zeros((n_joints, V), dtype=np.float32)
    np.add.at(W, (np.asarray(indices).ravel(), np.repeat(np.arange(V), indices.shape[1])),
              np.asarray(weights, dtype=np.float32).ravel())
    return W


class LinearBlendSkinner:
    """Precomputed LBS of one mesh: call with (J,3,4) or (J,4,4) skinning matrices."""

    def __init__(self, rest_vertices: np.ndarray, indices: np.ndarray, weights: np.ndarray,
                 n_joints: int, rest_normals: np.ndarray | None = None) -> None:
        self.n_vertices = len(rest_vertices)
        self.n_joints = int(n_joints)
        self._WT = dense_weights(indices, weights, n_joints)                  # (J,V)
        self._rest = np.ascontiguousarray(np.asarray(rest_vertices, dtype=np.float32).T)  # (3,V)
        self._rest_n = (None if rest_normals is None
                        else np.ascontiguousarray(np.asarray(rest_normals, dtype=np.float32).T))

    def __call__(self, matrices: np.ndarray, normals: bool = False):
        """Deformed vertices (V,3) float32 — a new array every call — and, with ``normals``,
        unit vertex normals (V,3) float32 (else None)."""
        M = np.asarray(matrices, dtype=np.float32)[:, :3, :4].reshape(self.n_joints, 12)
        B = M.T @ self._WT                                  # (12,V): row r = blended entry r
        x, y, z = self._rest
        out = np.empty((self.n_vertices, 3), dtype=np.float32)
        for r in range(3):
            o = out[:, r]
            np.multiply(B[4 * r], x, out=o)
            o += B[4 * r + 1] * y
            o += B[4 * r + 2] * z
            o += B[4 * r + 3]
        if not normals:
            return out, None
        if self._rest_n is None:
            raise ValueError("LinearBlendSkinner was built without rest normals")
        nx, ny, nz = self._rest_n
        rows = [B[4 * r] * nx + B[4 * r + 1] * ny + B[4 * r + 2] * nz for r in range(3)]
        inv_len = 1.0 / np.sqrt(np.maximum(rows[0] * rows[0] + rows[1] * rows[1] + rows[2] * rows[2], 1e-24))
        nrm = np.empty_like(out)
        for r in range(3):
            np.multiply(rows[r], inv_len, out=nrm[:, r])
        return out, nrm

"""Cotangent Laplacian and lumped vertex areas of a triangle mesh.

Implements the discrete Laplace–Beltrami operator of Pinkall & Polthier (1993) / Meyer et al.
(2003), "Discrete differential-geometry operators for triangulated 2-manifolds":

    (L u)_i = ½ Σ_j (cot α_ij + cot β_ij) (u_i − u_j)        (the *stiffness* matrix, ≥ 0)

with α_ij, β_ij the angles opposite edge ij, and the lumped (barycentric) mass
``M_ii = ⅓ Σ area of the triangles around i``. The area-normalised Laplacian is
``Δ = −M⁻¹ L``; it scales as 1/length², so a heat constant ``c / d²`` against it is scale free.

Non-manifold edges simply add the cotangents of every triangle on them; boundary edges (holes)
have a single cotangent, which is the natural (Neumann) boundary condition. Degenerate triangles
(area ≤ ``degenerate_tol`` × their longest edge²) contribute nothing: their cotangents are
undefined, and dropping them is what a zero-area triangle would contribute in the limit of its
area term; their vertices are still coupled through their other triangles.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

__all__ = ["cotangent_laplacian", "vertex_areas", "nondegenerate_faces"]


def nondegenerate_faces(V: np.ndarray, F: np.ndarray, degenerate_tol: float = 1e-10) -> np.ndarray:
    """Boolean mask of the faces whose area exceeds ``degenerate_tol`` × longest edge² (and whose
    three corners are distinct)."""
    P = V[F]
    e0, e1, e2 = P[:, 2] - P[:, 1], P[:, 0] - P[:, 2], P[:, 1] - P[:, 0]
    area2 = np.linalg.norm(np.cross(e1, e2), axis=1)
    longest2 = np.maximum.reduce([(e0 * e0).sum(1), (e1 * e1).sum(1), (e2 * e2).sum(1)])
    distinct = (F[:, 0] != F[:, 1]) & (F[:, 1] != F[:, 2]) & (F[:, 0] != F[:, 2])
    return distinct & (area2 > degenerate_tol * longest2) & np.isfinite(area2)


def vertex_areas(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Barycentric lumped mass: a third of the area of every face around each vertex, (V,) float64."""
    P = V[F]
    area = 0.5 * np.linalg.norm(np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]), axis=1)
    return np.bincount(F.ravel(), weights=np.repeat(area / 3.0, 3), minlength=len(V))


def cotangent_laplacian(V: np.ndarray, F: np.ndarray, degenerate_tol: float = 1e-10) -> sp.csr_matrix:
    """The symmetric positive semi-definite cotangent stiffness matrix ``L`` (V×V, float64).

    Rows sum to zero. ``-M⁻¹ L`` (``M = diag(vertex_areas(V, F))``) is the area-normalised
    Laplace–Beltrami operator. Faces that are degenerate are skipped (see the module docstring).
    """
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    F = F[nondegenerate_faces(V, F, degenerate_tol)]
    P = V[F]
    # Edge k is opposite corner k; the cotangent of the angle at corner k is
    # (u·v)/|u×v| with u, v the two edges leaving corner k.
    cross_norm = np.linalg.norm(np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]), axis=1)
    cots = np.empty((len(F), 3))
    for k in range(3):
        u = P[:, (k + 1) % 3] - P[:, k]
        v = P[:, (k + 2) % 3] - P[:, k]
        cots[:, k] = (u * v).sum(1) / cross_norm
    i = np.concatenate([F[:, 1], F[:, 2], F[:, 0]])
    j = np.concatenate([F[:, 2], F[:, 0], F[:, 1]])
    w = 0.5 * np.concatenate([cots[:, 0], cots[:, 1], cots[:, 2]])
    n = len(V)
    off = sp.coo_matrix((np.concatenate([-w, -w]), (np.concatenate([i, j]), np.concatenate([j, i]))),
                        shape=(n, n)).tocsr()
    diag = -np.asarray(off.sum(axis=1)).ravel()
    return (off + sp.diags(diag)).tocsr()

"""Preparing an artist's triangle soup for a solver: welding seam-split vertices, finding pieces.

Exporters (glTF in particular) split vertices along UV and normal seams, which cuts a closed
body into many open patches; a Laplacian over such a mesh diffuses nothing across the seams.
Welding by position (quantised to ``tol`` × the bounding-box diagonal) restores the surface;
the connected components (scipy.sparse.csgraph) are the real pieces of the character.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

__all__ = ["weld_vertices", "face_components"]


def weld_vertices(V: np.ndarray, F: np.ndarray, tol: float = 1e-6) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Merge vertices closer than ``tol`` × bbox diagonal (grid quantisation).

    Returns ``(V_welded, F_welded, inverse)`` with ``V_welded[inverse] ≈ V``; per-vertex data
    computed on the welded mesh maps back with ``data[inverse]``."""
    V = np.asarray(V, dtype=np.float64)
    diag = float(np.linalg.norm(V.max(0) - V.min(0))) if len(V) else 1.0
    step = max(tol * diag, np.finfo(float).tiny)
    cells = np.round((V - V.min(0)) / step).astype(np.int64)
    extent = cells.max(0) + 1 if len(V) else np.ones(3, np.int64)
    if np.prod(extent.astype(float)) < 2.0 ** 62:          # one integer per cell: a fast 1-D unique
        keys = (cells[:, 0] * extent[1] + cells[:, 1]) * extent[2] + cells[:, 2]
        _, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
    else:
        _, first, inverse = np.unique(cells, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.ravel()
    return V[first], inverse[np.asarray(F)], inverse


def face_components(n_vertices: int, F: np.ndarray) -> tuple[int, np.ndarray]:
    """Connected components of the vertex graph of faces ``F``: ``(count, label per vertex)``.
    Vertices in no face are components of their own."""
    F = np.asarray(F)
    i = np.concatenate([F[:, 0], F[:, 1], F[:, 2]])
    j = np.concatenate([F[:, 1], F[:, 2], F[:, 0]])
    graph = sp.coo_matrix((np.ones(len(i), dtype=np.int8), (i, j)), shape=(n_vertices, n_vertices))
    return connected_components(graph, directed=False)

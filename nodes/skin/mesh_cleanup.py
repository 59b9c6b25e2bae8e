"""Preparing an artist's triangle soup for a solver: welding seam-split vertices, finding pieces.

Exporters (glTF in particular) split vertices along UV and normal seams, which cuts a closed
body into many open patches; a Laplacian over such a mesh diffuses nothing across the seams.
Welding by position (quantised to ``tol`` × the bounding-box diagonal) restores the surface;
the connected components (scipy.sparse.csgraph) are the real pieces of the character.
"""

from __future__ import annotations

import numpy as np

__all__ = ["weld_vertices", "face_components", "vertex_normals", "read_obj_triangles"]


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
    import scipy.sparse as sp                      # not needed on a cached rig's start-up
    from scipy.sparse.csgraph import connected_components
    F = np.asarray(F)
    i = np.concatenate([F[:, 0], F[:, 1], F[:, 2]])
    j = np.concatenate([F[:, 1], F[:, 2], F[:, 0]])
    graph = sp.coo_matrix((np.ones(len(i), dtype=np.int8), (i, j)), shape=(n_vertices, n_vertices))
    return connected_components(graph, directed=False)


def vertex_normals(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Unit vertex normals, each the sum of its faces' unit normals weighted by the corner angle
    (Thürmer & Wüthrich 1998; what trimesh's ``vertex_normals`` computes), without trimesh."""
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    P = V[F]
    n = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    out = np.zeros_like(V)
    for k in range(3):
        u = P[:, (k + 1) % 3] - P[:, k]
        w = P[:, (k + 2) % 3] - P[:, k]
        cos = np.einsum("ij,ij->i", u, w) / np.maximum(np.linalg.norm(u, axis=1) * np.linalg.norm(w, axis=1), 1e-300)
        ang = np.arccos(np.clip(cos, -1.0, 1.0))
        np.add.at(out, F[:, k], n * ang[:, None])
    return out / np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-300)


def read_obj_triangles(text: str) -> tuple[np.ndarray, np.ndarray] | None:
    """Vertices and triangles (polygons fanned) of a plain Wavefront OBJ — ``v x y z`` and
    ``f a[/t[/n]] …`` with positive indices — in file order, ~20× faster than a general loader;
    None when the file uses anything else that matters (negative indices), so the caller can
    fall back to trimesh."""
    vs, fs = [], []
    for line in text.splitlines():
        if line.startswith("v "):
            vs.append(line[2:])
        elif line.startswith("f "):
            fs.append(line[2:].split())
    if not vs or not fs:
        return None
    try:
        V = np.array(" ".join(vs).split(), dtype=np.float64)
        rows = [len(v.split()) for v in vs[:1]]
        V = V.reshape(len(vs), -1)[:, :3] if V.size % len(vs) == 0 else None
        if V is None or rows[0] < 3:
            return None
        tris = []
        for f in fs:
            idx = [int(t.split("/", 1)[0]) for t in f]
            tris.extend((idx[0], idx[k], idx[k + 1]) for k in range(1, len(idx) - 1))
    except ValueError:
        return None
    F = np.asarray(tris, dtype=np.int64) - 1
    if F.size == 0 or F.min() < 0:
        return None
    return V, F

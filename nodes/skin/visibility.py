"""Which bones a surface vertex can "see": segment occlusion tests against the mesh itself.

Implements the visibility test of Baran & Popović 2007 ("Automatic rigging and animation of 3D
characters", §4): a bone counts for a vertex only if the segment from the vertex to its closest
point on the bone stays inside the character, i.e. crosses no triangle.

The caster is a uniform grid over the triangles' bounding boxes (about 2 triangles per cell),
walked cell by cell along each segment with Amanatides & Woo's 3-D DDA ("A fast voxel traversal
algorithm for ray tracing", Eurographics 1987), and Möller & Trumbore's ray–triangle test
("Fast, minimum storage ray-triangle intersection", 1997) on the triangles of each cell, in
numba (compiled once and cached on disk): no Open3D, whose import alone costs 1.4–7 s at
every ``rig build`` and skin-node start.

The segment runs from the bone towards the vertex, so the triangles around the vertex (which
contain the end point) are at t ≈ 1 and excluded by stopping at ``1 − end_tol``; any triangle,
front- or back-facing, crossed before that blocks the bone.
"""

from __future__ import annotations

import numpy as np

__all__ = ["MeshOccluder"]

def _compile():
    from .segment_kernels import blocked     # numba: only when weights are really computed
    return blocked


class MeshOccluder:
    """A grid over a triangle mesh answering "is the open segment a→b blocked by the surface?"."""

    def __init__(self, V: np.ndarray, F: np.ndarray, triangles_per_cell: float = 2.0) -> None:
        self.V = np.ascontiguousarray(V, dtype=np.float64)
        self.F = np.ascontiguousarray(F, dtype=np.int64)
        T = self.V[self.F]
        tlo, thi = T.min(1), T.max(1)
        pad = 1e-6 * (float(np.linalg.norm(self.V.max(0) - self.V.min(0))) or 1.0)
        self.lo = self.V.min(0) - pad
        ext = self.V.max(0) + pad - self.lo
        cell = float(np.cbrt(np.prod(np.maximum(ext, pad)) * triangles_per_cell / max(len(self.F), 1)))
        # never more than ~200 cells a side; a cell at least as large as the median triangle
        size = np.median(np.max(thi - tlo, axis=1)) if len(T) else cell
        cell = max(cell, float(ext.max()) / 200.0, 0.5 * float(size))
        self.cell = cell
        self.dims = np.maximum(np.ceil(ext / cell).astype(np.int64), 1)
        a = np.clip(np.floor((tlo - self.lo) / cell).astype(np.int64), 0, self.dims - 1)
        b = np.clip(np.floor((thi - self.lo) / cell).astype(np.int64), 0, self.dims - 1)
        span = b - a + 1
        counts = span.prod(1)
        tri = np.repeat(np.arange(len(self.F)), counts)
        # enumerate every cell of each triangle's box: offsets within the box
        first = np.repeat(np.cumsum(counts) - counts, counts)
        local = np.arange(counts.sum()) - first
        sy, sz = span[tri, 1], span[tri, 2]
        ox, rem = np.divmod(local, sy * sz)
        oy, oz = np.divmod(rem, sz)
        cid = ((a[tri, 0] + ox) * self.dims[1] + (a[tri, 1] + oy)) * self.dims[2] + (a[tri, 2] + oz)
        order = np.argsort(cid, kind="stable")
        self.cell_tris = tri[order].astype(np.int64)
        n_cells = int(np.prod(self.dims))
        self.cell_start = np.zeros(n_cells + 1, dtype=np.int64)
        np.cumsum(np.bincount(cid, minlength=n_cells), out=self.cell_start[1:])

    def segments_clear(self, starts: np.ndarray, ends: np.ndarray, end_tol: float = 1e-3) -> np.ndarray:
        """(N,) bool: True where the segment ``starts[i] → ends[i]`` crosses no triangle before
        the last ``end_tol`` fraction of its length. Zero-length segments are clear."""
        kernel = _compile()
        s = np.ascontiguousarray(starts, dtype=np.float64).reshape(-1, 3)
        e = np.ascontiguousarray(ends, dtype=np.float64).reshape(-1, 3)
        if len(s) == 0:
            return np.zeros(0, dtype=bool)
        return ~kernel(s, e, 1.0 - end_tol, self.V, self.F, self.lo, self.cell, self.dims,
                       self.cell_start, self.cell_tris)

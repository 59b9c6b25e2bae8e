"""Which bones a surface vertex can "see": segment occlusion tests against the mesh itself.

Implements the visibility test of Baran & Popović 2007 ("Automatic rigging and animation of 3D
characters", §4): a bone counts for a vertex only if the segment from the vertex to its closest
point on the bone stays inside the character, i.e. crosses no triangle. Pinocchio marches a
distance field; here each segment is one occlusion query of Open3D's ``RaycastingScene``
(Embree BVH), all of them in one batched call.

The ray is cast from the bone towards the vertex, so the triangles around the vertex (which
contain the end point) are at t ≈ 1 and excluded by stopping at ``1 − end_tol``; any triangle,
front- or back-facing, crossed before that blocks the bone.
"""

from __future__ import annotations

import numpy as np

__all__ = ["MeshOccluder"]


class MeshOccluder:
    """A BVH over a triangle mesh answering "is the open segment a→b blocked by the surface?"."""

    def __init__(self, V: np.ndarray, F: np.ndarray) -> None:
        import open3d as o3d   # 1.4 s to import: only when weights are really computed
        self._o3d = o3d
        self._scene = o3d.t.geometry.RaycastingScene()
        self._scene.add_triangles(np.ascontiguousarray(V, dtype=np.float32),
                                  np.ascontiguousarray(F, dtype=np.uint32))

    def segments_clear(self, starts: np.ndarray, ends: np.ndarray, end_tol: float = 1e-3) -> np.ndarray:
        """(N,) bool: True where the segment ``starts[i] → ends[i]`` crosses no triangle before
        the last ``end_tol`` fraction of its length. Zero-length segments are clear."""
        starts = np.asarray(starts, dtype=np.float32)
        rays = np.empty((len(starts), 6), dtype=np.float32)
        rays[:, :3] = starts
        rays[:, 3:] = np.asarray(ends, dtype=np.float32) - starts
        blocked = self._scene.test_occlusions(self._o3d.core.Tensor(rays), tnear=0.0, tfar=1.0 - end_tol).numpy()
        return ~blocked | ~np.any(rays[:, 3:] != 0, axis=1)

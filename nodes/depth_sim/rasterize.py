"""Z-buffer rasterisation of a triangle mesh through a pinhole camera (Catmull 1974; edge functions
after Pineda, "A parallel algorithm for polygon rasterization", SIGGRAPH 1988).

Why not ray casting: Open3D's ``RaycastingScene`` has to rebuild its BVH for every deformed mesh,
13 ms of CPU for the 26,756 triangles of the MakeHuman body (measured here), before the first
ray; a z-buffer touches each triangle once and costs ~1–2 ms (numba). For rays through the
sample points the result is the same: the nearest surface along each ray.

Samples: the image of W×H pixels is sampled ``s`` times per pixel in each direction (``s²``
samples a pixel); sample (row i, column j) looks through the image point
``u = (j + 0.5)/s − 0.5``, ``v = (i + 0.5)/s − 0.5`` (``s = 1``: the pixel's own coordinates).
Image coordinates of a camera-frame point (the sensor node's convention, +x the sensor's left,
+y up): ``u = cx − fx·x/z``, ``v = cy − fy·y/z``. Depth is interpolated as 1/z with screen-space
barycentrics, which is exact for planar triangles under perspective.

:func:`rasterize` returns the depth ``z`` (camera-frame z, metres, +inf where nothing was hit)
and the index of the triangle seen (−1 for none) per sample. Triangles with a vertex nearer
than ``near`` are skipped (nothing the sensor could measure comes that close).
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["rasterize"]

#: Sign of a front-facing (counter-clockwise from outside) triangle's screen-space area here.
CULL_SIGN = -1.0


@njit(cache=True, nogil=True)
def _raster(us, vs, zs, faces, zbuf, tri, near, cull):
    H, W = zbuf.shape
    for f in range(faces.shape[0]):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        za, zb, zc = zs[a], zs[b], zs[c]
        if za < near or zb < near or zc < near:
            continue
        ua, va, ub, vb, uc, vc = us[a], vs[a], us[b], vs[b], us[c], vs[c]
        area = (ub - ua) * (vc - va) - (vb - va) * (uc - ua)
        if area == 0.0 or area * cull < 0.0:
            continue
        j0 = max(int(np.ceil(min(ua, ub, uc))), 0)
        j1 = min(int(np.floor(max(ua, ub, uc))), W - 1)
        i0 = max(int(np.ceil(min(va, vb, vc))), 0)
        i1 = min(int(np.floor(max(va, vb, vc))), H - 1)
        if j0 > j1 or i0 > i1:
            continue
        inv_area = 1.0 / area
        iza, izb, izc = 1.0 / za, 1.0 / zb, 1.0 / zc
        for i in range(i0, i1 + 1):
            for j in range(j0, j1 + 1):
                # barycentric weights of a, b, c from the edge functions opposite each vertex
                wa = ((ub - j) * (vc - i) - (vb - i) * (uc - j)) * inv_area
                wb = ((uc - j) * (va - i) - (vc - i) * (ua - j)) * inv_area
                wc = 1.0 - wa - wb
                if wa < 0.0 or wb < 0.0 or wc < 0.0:
                    continue
                z = 1.0 / (wa * iza + wb * izb + wc * izc)
                if z < zbuf[i, j]:
                    zbuf[i, j] = z
                    tri[i, j] = f


def rasterize(points_camera: np.ndarray, faces: np.ndarray, width: int, height: int,
              fx: float, fy: float, cx: float, cy: float, supersample: int = 1,
              near: float = 0.05, cull_back_faces: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Depth (H·s, W·s) float32 (+inf = no surface) and triangle index (H·s, W·s) int32 (−1).

    ``cull_back_faces``: skip triangles facing away from the camera — exact, and about half the
    work, for a closed mesh whose triangles wind counter-clockwise seen from outside."""
    p = np.asarray(points_camera, dtype=np.float64)
    s = int(supersample)
    z = p[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = cx - fx * p[:, 0] / z
        v = cy - fy * p[:, 1] / z
    us = (u + 0.5) * s - 0.5
    vs = (v + 0.5) * s - 0.5
    zbuf = np.full((height * s, width * s), np.inf, dtype=np.float32)
    tri = np.full((height * s, width * s), -1, dtype=np.int32)
    _raster(np.ascontiguousarray(us), np.ascontiguousarray(vs), np.ascontiguousarray(z),
            np.ascontiguousarray(faces, dtype=np.int32), zbuf, tri, float(near),
            CULL_SIGN if cull_back_faces else 0.0)
    return zbuf, tri

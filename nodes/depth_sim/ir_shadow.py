"""The IR shadow of a structured-light camera, by shadow mapping (Williams, "Casting curved
shadows on curved surfaces", SIGGRAPH 1978).

A Kinect v1 measures depth only where the IR camera sees the projector's dot pattern. The
projector sits a baseline (7.5 cm) to the side of the camera (:meth:`KinectV1.projector_origin`,
the sensor's right), so beside every occluding edge there is a band the camera sees but the
projector does not light: no reading there. For a person in front of a wall the band lies on the
wall (and floor) on the side of the silhouette *away from the projector*, i.e. the sensor's left,
left in the image (+x, smaller u); its width grows with the gap between the occluder and the
surface behind it: ``≈ f·b·(1/z_front − 1/z_back)`` pixels.

:func:`shadowed` renders the body's depth from the projector (same orientation and intrinsics as
the camera, ``supersample`` times finer) and marks each camera-frame point that lies more than
``tolerance`` behind the surface the projector sees in its direction.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .rasterize import rasterize

__all__ = ["shadowed"]


@njit(cache=True, nogil=True)
def _lookup(points, zmap, bx, by, bz, fx, fy, cx, cy, s, tolerance, out):
    H, W = points.shape[0], points.shape[1]
    Hs, Ws = zmap.shape
    for i in range(H):
        for j in range(W):
            z = points[i, j, 2] - bz
            out[i, j] = False
            if z <= 1e-6:
                continue
            u = cx - fx * (points[i, j, 0] - bx) / z
            v = cy - fy * (points[i, j, 1] - by) / z
            jj = int(np.floor((u + 0.5) * s))
            ii = int(np.floor((v + 0.5) * s))
            if 0 <= ii < Hs and 0 <= jj < Ws and zmap[ii, jj] < z - tolerance:
                out[i, j] = True


def shadowed(points_camera: np.ndarray, vertices_camera: np.ndarray, faces: np.ndarray, camera,
             supersample: int = 2, tolerance: float = 0.03, cull_back_faces: bool = False) -> np.ndarray:
    """(H, W) bool: which of the (H, W, 3) camera-frame points (z = 0: none) the projector does
    not light."""
    b = camera.projector_origin()
    zmap, _ = rasterize(np.asarray(vertices_camera, dtype=np.float64) - b, faces, camera.width,
                        camera.height_px, camera.fx, camera.fy, camera.cx, camera.cy, supersample,
                        cull_back_faces=cull_back_faces)
    pts = np.ascontiguousarray(points_camera, dtype=np.float32)
    out = np.empty(pts.shape[:2], dtype=np.bool_)
    _lookup(pts, zmap, float(b[0]), float(b[1]), float(b[2]), camera.fx, camera.fy, camera.cx, camera.cy,
            int(supersample), float(tolerance), out)
    return out

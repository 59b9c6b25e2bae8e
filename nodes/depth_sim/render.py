"""One simulated Kinect v1 frame: the body, a floor and a back wall, seen through :class:`KinectV1`.

:func:`render_ideal` is the geometry: for each pixel the nearest surface along its sampling ray —
the body mesh by z-buffer (:mod:`.rasterize`), the floor (world y = 0) and a back wall (world
z = ``Room.wall``) analytically — its depth (camera z, metres, +inf = nothing), label
(:mod:`.body_parts`), the cosine between ray and surface normal, the 3D point, and whether the
IR projector lights it (:mod:`.ir_shadow`). With a random generator every pixel looks through a
random one of ``supersample²`` sub-pixel positions (the sensor's lateral jitter: ±0.25 output
px = ±0.5 native px at 320×240, ±0.25 px at 640×480); without one, through the pixel's own
coordinates (exact, for tests).

:func:`render_frame` adds what the sensor does (:class:`Artifacts`): IR shadow, grazing-angle
loss, IR-absorbing holes (blobs, and per-triangle loss such as hair), then the correlation
window (:mod:`.correlation_window`: rounded silhouettes, merged fingers, isolated losses
filled), frayed edges (:func:`.dropouts.edge_mask`), and :meth:`KinectV1.noise` (disparity
noise, 1/8 px quantisation, range). It returns the
``uint16`` depth in mm (0 = no reading) and the ``uint8`` labels of the *ideal* surface (what the
pixel looks at, also where the sensor lost it; mask with ``depth > 0`` for what it measured).

    depth, labels = render_frame(vertices_world, faces, face_labels, camera, rng)
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numba import njit

from . import body_parts
from .camera import KinectV1
from .correlation_window import window_median
from .dropouts import edge_mask, hole_mask, incidence_mask, probability_mask
from .ir_shadow import shadowed
from .rasterize import rasterize

__all__ = ["Room", "Artifacts", "IdealFrame", "render_ideal", "render_frame"]


@dataclass(frozen=True)
class Room:
    """The static scene: a floor at world y = 0 (``floor``), a wall facing the camera at world
    z = ``wall`` metres (None: no wall, nothing behind the performer within range)."""

    floor: bool = True
    wall: float | None = 4.5


@dataclass(frozen=True)
class Artifacts:
    """What the sensor model does to the ideal frame; :meth:`none` turns everything off."""

    jitter: bool = True
    shadow: bool = True
    window_native_px: float = 5.0     # correlation window (native px): 3×3 median at 320×240, 5×5 at 640×480
    edge_dropout: float = 0.08        # probability of losing a pixel beside a depth jump (after the window)
    edge_jump_m: float = 0.05
    incidence_start_deg: float = 75.0
    incidence_end_deg: float = 88.0
    hole_fraction: float = 0.004      # of the body's pixels in IR-absorbing blobs (before the window)
    hole_size_px: float = 1.5         # blob radius at 320×240 (doubled at 640×480)
    noise: bool = True                # axial (disparity) noise; quantisation is always applied

    @classmethod
    def none(cls) -> "Artifacts":
        return cls(jitter=False, shadow=False, window_native_px=0.0, edge_dropout=0.0, incidence_start_deg=90.0,
                   incidence_end_deg=91.0, hole_fraction=0.0, noise=False)


@dataclass
class IdealFrame:
    depth: np.ndarray        # (H, W) float32 metres, +inf = no surface
    labels: np.ndarray       # (H, W) uint8, body_parts.LEGEND
    cos_incidence: np.ndarray  # (H, W) float32 |cos| between ray and surface normal (1 = head-on)
    triangle: np.ndarray     # (H, W) int32 body triangle seen, -1 for floor / wall / nothing
    points: np.ndarray       # (H, W, 3) float32 camera frame
    lit: np.ndarray          # (H, W) bool: the projector lights it (True everywhere without shadow)


@njit(cache=True, nogil=True)
def _composite(zb, tb, oi, oj, s, P, faces, face_labels, fx, fy, cx, cy, planes, plane_labels,
               depth, labels, cos, tri, points):
    """Per pixel: the chosen sub-sample of the body's z-buffer, the floor and wall planes
    (n·p + off = 0, camera frame) along the same ray, the nearest of them."""
    H, W = depth.shape
    for i in range(H):
        for j in range(W):
            a, b = oi[i, j], oj[i, j]
            du = (b + 0.5) / s - 0.5
            dv = (a + 0.5) / s - 0.5
            dx = -(j + du - cx) / fx
            dy = -(i + dv - cy) / fy
            inv_len = 1.0 / np.sqrt(dx * dx + dy * dy + 1.0)
            z = zb[i * s + a, j * s + b]
            t = tb[i * s + a, j * s + b]
            lab = 0
            c = 0.0
            if t >= 0:
                lab = face_labels[t]
                f0, f1, f2 = faces[t, 0], faces[t, 1], faces[t, 2]
                e1x, e1y, e1z = P[f1, 0] - P[f0, 0], P[f1, 1] - P[f0, 1], P[f1, 2] - P[f0, 2]
                e2x, e2y, e2z = P[f2, 0] - P[f0, 0], P[f2, 1] - P[f0, 1], P[f2, 2] - P[f0, 2]
                nx, ny, nz = e1y * e2z - e1z * e2y, e1z * e2x - e1x * e2z, e1x * e2y - e1y * e2x
                nn = np.sqrt(nx * nx + ny * ny + nz * nz)
                if nn > 0:
                    c = abs(nx * dx + ny * dy + nz) / nn * inv_len
            for k in range(planes.shape[0]):
                nd = planes[k, 0] * dx + planes[k, 1] * dy + planes[k, 2]
                if nd != 0.0:
                    tp = -planes[k, 3] / nd
                    if tp > 0 and tp < z:
                        z = tp
                        t = -1
                        lab = plane_labels[k]
                        c = abs(nd) * inv_len
            depth[i, j] = z
            labels[i, j] = lab
            cos[i, j] = c
            tri[i, j] = t
            if z < np.inf:
                points[i, j, 0] = dx * z
                points[i, j, 1] = dy * z
                points[i, j, 2] = z
            else:
                points[i, j, 0] = 0.0
                points[i, j, 1] = 0.0
                points[i, j, 2] = 0.0


def render_ideal(vertices_world: np.ndarray, faces: np.ndarray, face_labels: np.ndarray, camera: KinectV1,
                 room: Room = Room(), rng: np.random.Generator | None = None, *, supersample: int = 2,
                 shadow: bool = True, timings: dict | None = None, cull_back_faces: bool = False) -> IdealFrame:
    """The noise-free frame (see the module docstring). ``vertices_world`` may be empty (no body).
    ``timings`` (a dict) receives the ms of each stage: raster, composite, shadow.
    ``cull_back_faces`` for a closed, outward-wound mesh (:attr:`Body.closed`): half the raster work."""
    t0 = time.perf_counter()
    H, W = camera.shape
    P = camera.to_camera(np.asarray(vertices_world, dtype=np.float64).reshape(-1, 3))
    faces = np.ascontiguousarray(faces, dtype=np.int32).reshape(-1, 3)
    s = supersample if rng is not None else 1
    if len(faces) and len(P):
        zb, tb = rasterize(P, faces, W, H, camera.fx, camera.fy, camera.cx, camera.cy, s,
                           cull_back_faces=cull_back_faces)
    else:
        zb, tb = np.full((H * s, W * s), np.inf, np.float32), np.full((H * s, W * s), -1, np.int32)
    if s > 1:
        oi = rng.integers(0, s, size=(H, W), dtype=np.int32)
        oj = rng.integers(0, s, size=(H, W), dtype=np.int32)
    else:
        oi = oj = np.zeros((H, W), dtype=np.int32)
    planes, plane_labels = [], []
    if room.floor:
        n_f, h = camera.floor_plane()
        planes.append([*n_f, h])
        plane_labels.append(body_parts.FLOOR)
    if room.wall is not None:
        # world z = wall  <=>  R[2]·p + t_z − wall = 0 in the camera frame
        planes.append([*camera.R[2], float(camera.t[2] - room.wall)])
        plane_labels.append(body_parts.WALL)
    t1 = time.perf_counter()
    depth = np.empty((H, W), np.float32)
    labels = np.empty((H, W), np.uint8)
    cos = np.empty((H, W), np.float32)
    tri = np.empty((H, W), np.int32)
    points = np.empty((H, W, 3), np.float32)
    _composite(zb, tb, oi, oj, s, P, faces, np.ascontiguousarray(face_labels, dtype=np.uint8).reshape(-1),
               camera.fx, camera.fy, camera.cx, camera.cy, np.array(planes, dtype=np.float64).reshape(-1, 4),
               np.array(plane_labels, dtype=np.uint8), depth, labels, cos, tri, points)
    t2 = time.perf_counter()
    lit = np.ones((H, W), dtype=bool)
    if shadow and len(faces) and len(P):
        lit = ~shadowed(points, P, faces, camera, cull_back_faces=cull_back_faces)
    if timings is not None:
        t3 = time.perf_counter()
        timings.update(raster=(t1 - t0) * 1e3, composite=(t2 - t1) * 1e3, shadow=(t3 - t2) * 1e3)
    return IdealFrame(depth, labels, cos, tri, points, lit)


def render_frame(vertices_world: np.ndarray, faces: np.ndarray, face_labels: np.ndarray, camera: KinectV1,
                 rng: np.random.Generator, *, room: Room = Room(), artifacts: Artifacts = Artifacts(),
                 face_dropout: np.ndarray | None = None, ideal_out: list | None = None,
                 timings: dict | None = None, cull_back_faces: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """(H, W) uint16 depth in mm (0 = no reading) and (H, W) uint8 labels of one frame.

    ``face_dropout`` (F,) float: per-triangle probability that the sensor gets nothing back
    (IR-absorbing hair or cloth). ``ideal_out``: a list that receives the :class:`IdealFrame`.
    ``timings`` (a dict) receives the ms of each stage (raster, composite, shadow, dropouts, noise)."""
    a = artifacts
    ideal = render_ideal(vertices_world, faces, face_labels, camera, room, rng if a.jitter else None,
                         shadow=a.shadow, timings=timings, cull_back_faces=cull_back_faces)
    t0 = time.perf_counter()
    if ideal_out is not None:
        ideal_out.append(ideal)
    z = ideal.depth
    # what the projector does not light or the surface does not return, before the window
    lost = ~ideal.lit
    if a.incidence_start_deg < 90.0:
        lost |= incidence_mask(ideal.cos_incidence, rng, a.incidence_start_deg, a.incidence_end_deg)
    body = ideal.labels >= body_parts.BODY
    scale = camera.width / 320.0
    if a.hole_fraction > 0 and body.any():
        lost |= hole_mask(z.shape, rng, a.hole_fraction, a.hole_size_px * scale, region=body)
    if face_dropout is not None:
        tri = ideal.triangle
        hit = tri >= 0
        p = np.zeros(z.shape, dtype=np.float32)
        p[hit] = np.asarray(face_dropout, dtype=np.float32)[tri[hit]]
        lost |= probability_mask(p, rng)
    z = np.where(lost, np.float32(np.inf), z)
    radius = int(round((a.window_native_px / camera.binning - 1.0) / 2.0))
    if radius > 0 and body.any():
        # only around the body: floor and wall are planes (the window changes nothing there but
        # the ends of the shadow band, which lie within f·b/z of the silhouette)
        rows, cols = np.flatnonzero(body.any(axis=1)), np.flatnonzero(body.any(axis=0))
        m = radius + int(np.ceil(camera.fx * camera.baseline / max(float(ideal.depth[body].min()), 0.3)))
        r0, r1 = max(rows[0] - m, 0), min(rows[-1] + m + 1, z.shape[0])
        c0, c1 = max(cols[0] - m, 0), min(cols[-1] + m + 1, z.shape[1])
        z[r0:r1, c0:c1] = window_median(z[r0:r1, c0:c1], radius)
    lost = edge_mask(z, rng, a.edge_dropout, a.edge_jump_m)
    z = np.where(lost, np.inf, z)
    t1 = time.perf_counter()
    depth = camera.noise(z, rng if a.noise else None)
    if timings is not None:
        timings.update(dropouts=(t1 - t0) * 1e3, noise=(time.perf_counter() - t1) * 1e3)
    return depth, ideal.labels

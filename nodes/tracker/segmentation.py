"""Person segmentation in a depth image: floor-plane RANSAC and the nearest person-sized blob.

Implements the pre-processing of model-based depth trackers (Ganapathi et al. ECCV 2012 §3,
Wei, Zhang & Chai 2012 §4): back-project the depth image (pinhole; the camera frame of
:mod:`messages.joint_sets`: ``x = -(u - cx) z / fx``, ``y = -(v - cy) z / fy``), fit the floor by
RANSAC (Fischler & Bolles 1981) on points low in the image, drop floor points, cut the image at
depth discontinuities and keep the connected component nearest to the camera whose metric size
is that of a person. Works on a strided view of the image (no copy of the full frame).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage


@dataclass
class Intrinsics:
    fx: float
    fy: float
    cx: float
    cy: float


@dataclass
class Floor:
    normal: np.ndarray      # (3,) unit, pointing up (towards the camera's side of the floor)
    offset: float           # d in normal·p + d = 0
    inliers: int = 0
    rms: float = 0.0

    def distance(self, points: np.ndarray) -> np.ndarray:
        return points @ self.normal + self.offset


@dataclass
class Segment:
    """The person found in one frame (all arrays at the strided resolution)."""
    mask: np.ndarray        # (h, w) bool, person pixels
    free: np.ndarray        # (h, w) bool, pixels seen to be empty in front of the background (not
                            # the person, not invalid, not floor, not an occluder in front)
    points: np.ndarray      # (N, 3) metres, the person's points (subsampled to at most max_points)
    z: np.ndarray           # (h, w) metres, the strided depth (0 = invalid)
    stride: int
    intrinsics: Intrinsics  # of the strided image
    height: float           # metric extent of the blob along the floor normal (or image vertical)
    centroid: np.ndarray    # (3,)


def strided(depth: np.ndarray, k: Intrinsics, stride: int) -> tuple[np.ndarray, Intrinsics]:
    """Depth in metres (float32) at every ``stride``-th pixel, and the intrinsics of that image."""
    z = depth[::stride, ::stride].astype(np.float32) * np.float32(1e-3)
    s = float(stride)
    return z, Intrinsics(k.fx / s, k.fy / s, (k.cx - (s - 1) / 2) / s, (k.cy - (s - 1) / 2) / s)


def back_project(z: np.ndarray, k: Intrinsics, mask: np.ndarray | None = None) -> np.ndarray:
    """(N, 3) camera-frame points of the pixels in ``mask`` (default: every valid pixel)."""
    if mask is None:
        mask = z > 0
    v, u = np.nonzero(mask)
    zz = z[v, u]
    return np.stack([-(u - k.cx) * zz / k.fx, -(v - k.cy) * zz / k.fy, zz], axis=1)


def fit_floor(points: np.ndarray, rng: np.random.Generator, *, iterations: int = 120,
              threshold: float = 0.02, up_hint=(0.0, 1.0, 0.0), max_tilt_deg: float = 45.0,
              min_inliers: int = 200, min_spread: float = 0.25) -> Floor | None:
    """RANSAC plane whose normal is within ``max_tilt_deg`` of ``up_hint``; None if none is supported.

    Refined by least squares on the inliers. The normal is oriented so that the camera is above
    the floor (offset > 0); the inliers must spread ``min_spread`` m (standard deviation) along
    both directions of the plane.
    """
    n_pts = len(points)
    if n_pts < max(min_inliers, 3):
        return None
    up = np.asarray(up_hint, float)
    cos_tilt = np.cos(np.radians(max_tilt_deg))
    idx = rng.integers(0, n_pts, size=(iterations, 3))
    a, b, c = points[idx[:, 0]], points[idx[:, 1]], points[idx[:, 2]]
    normals = np.cross(b - a, c - a)
    norms = np.linalg.norm(normals, axis=1)
    ok = norms > 1e-9
    normals[ok] /= norms[ok, None]
    normals *= np.sign(normals @ up)[:, None]
    ok &= normals @ up > cos_tilt
    if not ok.any():
        return None
    normals, a = normals[ok], a[ok]
    offsets = -np.einsum("ij,ij->i", normals, a)
    sample = points if n_pts <= 3000 else points[rng.integers(0, n_pts, 3000)]
    counts = (np.abs(sample @ normals.T + offsets) < threshold).sum(axis=0)
    best = int(np.argmax(counts))
    inl = points[np.abs(points @ normals[best] + offsets[best]) < threshold]
    if len(inl) < min_inliers:
        return None
    centre = inl.mean(axis=0)
    _, sv, vt = np.linalg.svd(inl - centre, full_matrices=False)
    n = vt[2] * np.sign(vt[2] @ up)
    d = -float(n @ centre)
    if d < 0.2 or n @ up < cos_tilt:   # the camera stands above the floor; the floor is level-ish
        return None
    # a floor is a wide surface: not a person's belly filling the lower half of the image
    spread = sv[:2] / np.sqrt(len(inl))
    if spread[1] < min_spread:
        return None
    rms = float(np.sqrt(np.mean((inl @ n + d) ** 2)))
    return Floor(n.astype(np.float64), d, len(inl), rms)


def person_segment(z: np.ndarray, k: Intrinsics, stride: int, floor: Floor | None, *,
                   floor_margin: float = 0.03, max_range: float = 6.0, edge_jump: float = 0.08,
                   min_height: float = 0.35, max_height: float = 2.4, max_width: float = 2.0,
                   min_pixels: int = 60, max_points: int = 1500,
                   rng: np.random.Generator | None = None) -> Segment | None:
    """The nearest connected, person-sized region of ``z`` (strided depth in metres), or None.

    Pixels on the floor (within ``floor_margin``), beyond ``max_range`` or on a depth
    discontinuity larger than ``edge_jump`` (which separates a person from a wall behind) are
    cut before labelling.
    """
    measured = z > 0
    # scattered dropouts (hair, edges) would cut the blob into pieces: for connectivity only, a
    # missing pixel takes the nearest depth among its 3×3 neighbours
    near = ndimage.grey_erosion(np.where(measured, z, np.float32(np.inf)), size=(3, 3))
    z_conn = np.where(measured, z, np.where(np.isfinite(near), near, 0.0))
    valid = (z_conn > 0.3) & (z_conn < max_range)
    pts_all = None
    floor_px = np.zeros_like(valid)
    if floor is not None:
        v, u = np.nonzero(valid)
        zz = z[v, u]
        pts_all = np.stack([-(u - k.cx) * zz / k.fx, -(v - k.cy) * zz / k.fy, zz], axis=1)
        above = floor.distance(pts_all) > floor_margin
        valid[v[~above], u[~above]] = False
        floor_px[v[~above], u[~above]] = True
    # depth discontinuities: a pixel whose 4-neighbour differs by more than edge_jump (scaled
    # with depth: the sensor's step grows with z) is a boundary
    zc = np.where(valid, z_conn, 0.0)
    jump = edge_jump * np.maximum(zc, 1.0) / 2.0
    edge = np.zeros_like(valid)
    # only between two valid pixels: dropouts (0) are not discontinuities
    dzx = (np.abs(np.diff(zc, axis=1)) > jump[:, 1:]) & valid[:, 1:] & valid[:, :-1]
    dzy = (np.abs(np.diff(zc, axis=0)) > jump[1:, :]) & valid[1:, :] & valid[:-1, :]
    edge[:, 1:] |= dzx
    edge[:, :-1] |= dzx
    edge[1:, :] |= dzy
    edge[:-1, :] |= dzy
    core = valid & ~edge
    labels, n = ndimage.label(core, structure=np.ones((3, 3)))
    if n == 0:
        return None
    sizes = np.bincount(labels.ravel(), minlength=n + 1)
    candidates = np.nonzero(sizes >= min_pixels)[0]
    candidates = candidates[candidates > 0]
    if len(candidates) == 0:
        return None
    objs = ndimage.find_objects(labels)
    best, best_z, best_height = None, np.inf, 0.0
    for lab in candidates:
        sl = objs[lab - 1]
        sub = labels[sl] == lab
        zs = z_conn[sl][sub]
        zmed = float(np.median(zs))
        if zmed >= best_z:
            continue
        h_px = sl[0].stop - sl[0].start
        w_px = sl[1].stop - sl[1].start
        height = h_px * zmed / k.fy
        width = w_px * zmed / k.fx
        if not (min_height <= height <= max_height and width <= max_width):
            continue
        # a person is a solid object: reject thin depth shells (walls seen edge-on) by depth spread
        if np.percentile(zs, 95) - np.percentile(zs, 5) > 1.5:
            continue
        best, best_z, best_height = lab, zmed, height
    if best is None:
        return None
    sl = objs[best - 1]
    mask = np.zeros_like(valid)
    mask[sl] = labels[sl] == best
    # grow back over the cut edge pixels that touch the blob at a similar depth (limb outlines)
    grown = ndimage.binary_dilation(mask) & valid & edge
    grown &= np.abs(z_conn - best_z) < 1.0
    mask |= grown
    # dropouts inside the body are not background
    mask = ndimage.binary_fill_holes(ndimage.binary_closing(mask, iterations=1)) & (measured | ~valid) | mask
    # the floor is free space too (a leg drawn over it is wrong), except right under the body
    # where the floor margin removed the soles of the feet
    near_body = ndimage.binary_dilation(mask, iterations=3)
    free = measured & ~mask & ~(floor_px & near_body) & (z > best_z - 0.3)
    free = ndimage.binary_erosion(free, iterations=1, border_value=1)   # edge pixels are unreliable
    pts = back_project(z, k, mask & measured)
    if floor is not None and len(pts):
        pts = pts[floor.distance(pts) > floor_margin]
        mask_pts = pts
    else:
        mask_pts = pts
    if len(mask_pts) < min_pixels // 2:
        return None
    centroid = mask_pts.mean(axis=0)
    if floor is not None:
        hh = floor.distance(mask_pts)
        best_height = float(np.percentile(hh, 99.5))
    if len(mask_pts) > max_points:
        rng = rng or np.random.default_rng(0)
        mask_pts = mask_pts[rng.choice(len(mask_pts), max_points, replace=False)]
    return Segment(mask=mask, free=free, points=mask_pts, z=z, stride=stride, intrinsics=k, height=best_height,
                   centroid=centroid)

"""Where a Kinect v1 returns no depth besides the IR shadow (:mod:`.ir_shadow`): the pixel masks
of the simulator, each a plain function of the ideal frame and a random generator.

* :func:`edge_mask` — pixels beside a depth discontinuity. The sensor matches a correlation
  window of the dot pattern; a window that straddles a jump in depth matches neither surface, so
  silhouettes fray (Khoshelham & Oude Elberink 2012; visible on every real frame in
  ``shared/data/depth/skeltrack``). Each such pixel is lost with probability ``p``.
* :func:`incidence_mask` — surfaces seen at a grazing angle return too little of the pattern:
  the loss probability rises linearly from 0 at ``start_deg`` to 1 at ``end_deg`` between the
  viewing ray and the surface normal (the far floor, the sides of the body).
* :func:`hole_mask` — blobs of missing data where the surface absorbs IR (dark cloth, shiny
  spots): random discs covering a ``fraction`` of the body, not salt-and-pepper.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["depth_edges", "edge_mask", "incidence_mask", "hole_mask", "probability_mask"]


def depth_edges(z: np.ndarray, jump_m: float = 0.05, jump_rel: float = 0.02) -> np.ndarray:
    """(H, W) bool: pixels with depth whose 4-neighbourhood holds a depth more than
    max(jump_m, jump_rel·z) away (either side of the edge, the nearer z deciding); missing depth
    (inf) counts as far."""
    out = np.zeros(z.shape, dtype=np.bool_)
    _edges(np.ascontiguousarray(z, dtype=np.float32), float(jump_m), float(jump_rel), out)
    return out


@njit(cache=True, nogil=True)
def _edges(z, jump_m, jump_rel, out):
    H, W = z.shape
    for i in range(H):
        for j in range(W):
            a = z[i, j]
            if not np.isfinite(a):
                continue
            for di, dj in ((1, 0), (0, 1)):
                ii, jj = i + di, j + dj
                if ii >= H or jj >= W:
                    continue
                b = z[ii, jj]
                near = min(a, b)
                if abs(b - a) > max(jump_m, jump_rel * near) or not np.isfinite(b):
                    out[i, j] = True
                    if np.isfinite(b):
                        out[ii, jj] = True


def _sample(candidates: np.ndarray, p, rng: np.random.Generator) -> np.ndarray:
    """Bool mask: each True of ``candidates`` kept with probability ``p`` (scalar or per pixel),
    drawing random numbers only for the candidates."""
    out = np.zeros(candidates.shape, dtype=bool)
    idx = np.flatnonzero(candidates)
    if len(idx):
        prob = p if np.isscalar(p) else np.asarray(p).ravel()[idx]
        out.ravel()[idx] = rng.random(len(idx), dtype=np.float32) < prob
    return out


def edge_mask(z: np.ndarray, rng: np.random.Generator, p: float = 0.35, jump_m: float = 0.05) -> np.ndarray:
    """(H, W) bool: edge pixels lost this frame."""
    if p <= 0:
        return np.zeros(z.shape, dtype=bool)
    return _sample(depth_edges(z, jump_m), p, rng)


def incidence_mask(cos_incidence: np.ndarray, rng: np.random.Generator, start_deg: float = 75.0,
                   end_deg: float = 88.0) -> np.ndarray:
    """(H, W) bool: pixels lost to a grazing view (``cos_incidence`` = |cos| of ray vs normal)."""
    c0, c1 = np.cos(np.radians(start_deg)), np.cos(np.radians(end_deg))
    p = np.clip((c0 - cos_incidence) / max(c0 - c1, 1e-6), 0.0, 1.0)
    return _sample(p > 0, p, rng)


def probability_mask(p: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """(H, W) bool: each pixel lost with its own probability ``p``."""
    return _sample(p > 0, p, rng)


def hole_mask(shape: tuple[int, int], rng: np.random.Generator, fraction: float = 0.01,
              size_px: float = 2.0, region: np.ndarray | None = None) -> np.ndarray:
    """(H, W) bool: round blobs (radius ≈ ``size_px``, random) covering about ``fraction`` of
    ``region`` (default: the whole image)."""
    H, W = shape
    out = np.zeros(shape, dtype=bool)
    if fraction <= 0:
        return out
    area = float(region.sum()) if region is not None else float(H * W)
    if area == 0:
        return out
    # radii size·U(0.6, 1.6): E[radius²] = 1.293·size²
    n = rng.poisson(fraction * area / (np.pi * 1.293 * size_px ** 2))
    if n == 0:
        return out
    radius = size_px * rng.uniform(0.6, 1.6, size=n)
    if region is not None:
        idx = np.flatnonzero(region)
        centres = idx[rng.integers(0, len(idx), size=n)]
        ci, cj = np.divmod(centres, W)
    else:
        ci, cj = rng.integers(0, H, size=n), rng.integers(0, W, size=n)
    _discs(out, ci.astype(np.int64), cj.astype(np.int64), radius)
    return out


@njit(cache=True, nogil=True)
def _discs(out, ci, cj, radius):
    H, W = out.shape
    for k in range(ci.shape[0]):
        r = radius[k]
        ri = int(np.ceil(r))
        for i in range(max(ci[k] - ri, 0), min(ci[k] + ri + 1, H)):
            for j in range(max(cj[k] - ri, 0), min(cj[k] + ri + 1, W)):
                if (i - ci[k]) ** 2 + (j - cj[k]) ** 2 <= r * r:
                    out[i, j] = True

"""Where a Kinect v1 returns no depth besides the IR shadow (:mod:`.ir_shadow`): the pixel masks
of the simulator, each a plain function of the ideal frame and a random generator.

* :func:`edge_mask` — pixels beside a depth discontinuity. The sensor matches a correlation
  window of the dot pattern; a window that straddles a jump in depth matches neither surface, so
  silhouettes fray (Khoshelham & Oude Elberink 2012; visible on every real frame in
  ``shared/data/depth/skeltrack``). Each such pixel is lost with probability ``p``.
* :func:`incidence_mask` — surfaces seen at a grazing angle return too little of the pattern:
  the loss probability rises linearly from 0 at ``start_deg`` to 1 at ``end_deg`` between the
  viewing ray and the surface normal (the far floor, the sides of the body).
* :func:`hole_mask` — blobs of missing data where the surface absorbs IR (hair, dark cloth): a
  coarse white-noise field, smoothed, thresholded at its ``fraction`` quantile and upsampled, so
  holes come as blobs of ≈ ``size_px`` pixels, not salt-and-pepper.
"""

from __future__ import annotations

import numpy as np

__all__ = ["depth_edges", "edge_mask", "incidence_mask", "hole_mask", "probability_mask"]


def depth_edges(z: np.ndarray, jump_m: float = 0.05, jump_rel: float = 0.02) -> np.ndarray:
    """(H, W) bool: pixels whose 4-neighbourhood holds a depth more than max(jump_m, jump_rel·z)
    away (either side of the edge); missing depth (inf) counts as far."""
    zz = np.where(np.isfinite(z), z, 1e4).astype(np.float32)
    thr = np.maximum(np.float32(jump_m), np.float32(jump_rel) * np.minimum(zz, 20.0))
    edge = np.zeros(z.shape, dtype=bool)
    dv = np.abs(zz[1:] - zz[:-1]) > np.minimum(thr[1:], thr[:-1])
    dh = np.abs(zz[:, 1:] - zz[:, :-1]) > np.minimum(thr[:, 1:], thr[:, :-1])
    edge[1:] |= dv
    edge[:-1] |= dv
    edge[:, 1:] |= dh
    edge[:, :-1] |= dh
    return edge & np.isfinite(z)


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
              size_px: int = 4) -> np.ndarray:
    """(H, W) bool: blobs covering about ``fraction`` of the image."""
    H, W = shape
    if fraction <= 0:
        return np.zeros(shape, dtype=bool)
    s = max(int(size_px), 1)
    h, w = -(-H // s) + 2, -(-W // s) + 2
    f = rng.random((h, w), dtype=np.float32)
    f = (f[:-2, :-2] + f[1:-1, :-2] + f[2:, :-2] + f[:-2, 1:-1] + 4 * f[1:-1, 1:-1] + f[2:, 1:-1]
         + f[:-2, 2:] + f[1:-1, 2:] + f[2:, 2:])
    coarse = f < np.quantile(f, fraction)
    oi, oj = rng.integers(0, s, size=2)
    full = np.repeat(np.repeat(coarse, s, axis=0), s, axis=1)
    full = np.pad(full, ((s, s), (s, s)))[s - oi + s // 2: s - oi + s // 2 + H, s - oj + s // 2: s - oj + s // 2 + W]
    return full

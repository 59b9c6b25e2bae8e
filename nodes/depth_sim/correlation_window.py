"""The Kinect's correlation window as a median filter on depth (the depth a block matcher reports
is the one most of its window agrees on).

A PrimeSense sensor finds each pixel's disparity by matching a window of the IR dot pattern
(≈ 9×9 native pixels; Khoshelham & Oude Elberink 2012; Konolige & Mihelich, "Technical
description of Kinect calibration", ROS wiki 2011). Consequences seen in real frames
(``shared/data/depth/skeltrack``): silhouettes are rounded and never a pixel thin, fingers merge
into a blob, isolated lost pixels are filled while clustered ones stay holes, and there are few
mixed ("flying") depths at edges. :func:`window_median` reproduces that with a median over a
(2r+1)² window in which "no reading" counts as farther than any depth: a pixel keeps a surface
when most of its window sees one, and gets the middle depth of what the window sees.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["window_median"]


@njit(cache=True, nogil=True)
def _median(z, r, jump_m, jump_rel, out):
    H, W = z.shape
    n = (2 * r + 1) * (2 * r + 1)
    buf = np.empty(n, dtype=np.float32)
    for i in range(H):
        for j in range(W):
            c = z[i, j]
            # one continuous surface in the window (no jump, no missing reading): its median is
            # the centre, up to curvature — only windows with an edge or a hole are sorted
            smooth = np.isfinite(c)
            if smooth:
                step = jump_m + jump_rel * c
                for ii in range(max(i - r, 0), min(i + r + 1, H)):
                    for jj in range(max(j - r, 0), min(j + r + 1, W)):
                        if not abs(z[ii, jj] - c) <= step * max(abs(ii - i), abs(jj - j)):
                            smooth = False
            if smooth:
                out[i, j] = c
                continue
            k = 0
            for ii in range(i - r, i + r + 1):
                for jj in range(j - r, j + r + 1):
                    v = z[ii, jj] if (0 <= ii < H and 0 <= jj < W) else c
                    m = k                  # insertion sort into buf[:k]
                    while m > 0 and buf[m - 1] > v:
                        buf[m] = buf[m - 1]
                        m -= 1
                    buf[m] = v
                    k += 1
            out[i, j] = buf[k // 2]


def window_median(depth: np.ndarray, radius: int, jump_m: float = 0.05, jump_rel: float = 0.02) -> np.ndarray:
    """(H, W) float32 median of each (2·radius+1)² window; +inf (no reading) sorts last.
    A window without a jump (neighbours within (jump_m + jump_rel·z) per pixel of the centre)
    keeps its centre — the median of one continuous surface, to within its curvature."""
    z = np.ascontiguousarray(depth, dtype=np.float32)
    if radius <= 0:
        return z.copy()
    if np.isnan(z).any():
        z = np.where(np.isnan(z), np.float32(np.inf), z)
    out = np.empty_like(z)
    _median(z, int(radius), float(jump_m), float(jump_rel), out)
    return out

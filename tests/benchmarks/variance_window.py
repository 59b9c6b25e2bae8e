"""The paper's outlier test (Ma, Xu & Liu §2.3): windows whose variance exceeds a threshold σ.

The take is split into consecutive windows of ``window`` frames; in each, the variance of every
channel around the window's mean is computed, and when any channel's variance exceeds ``sigma``
every frame of the window is an outlier. Kept as the reference to compare against: motion raises a
window's variance as much as a wrong frame does, so the threshold trades missed wrong frames
against rejected fast motion.
"""

from __future__ import annotations

import numpy as np


def variance_window_outliers(x: np.ndarray, window: int = 5, sigma: float = 1e-3) -> np.ndarray:
    """Boolean (T,) outlier mask for ``x`` (T, C, …); variance per channel summed over trailing axes."""
    x = np.asarray(x, dtype=float)
    t = x.shape[0]
    flat = x.reshape(t, x.shape[1] if x.ndim > 1 else 1, -1)
    out = np.zeros(t, dtype=bool)
    for start in range(0, t, window):
        seg = flat[start:start + window]
        if len(seg) < 2:
            continue
        var = seg.var(axis=0).sum(axis=-1)  # per channel: trace of the covariance
        out[start:start + window] = bool(np.any(var > sigma))
    return out

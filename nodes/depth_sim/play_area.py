"""Keeping a travelling clip inside the camera's play area: a treadmill for slow drift.

Walks and runs in the mocap clips cover 4–5 m; placed in front of a Kinect they would leave its
field of view or walk into it (the sensor sees a full body only between ≈ 2.3 and 3.5 m). Real
users stay in the play area, so the simulator takes the clip's *slow* horizontal travel out where
it would leave a box around the stage centre: the pelvis track is smoothed over ``window``
frames, the smoothed track is clamped to the box, and every frame is shifted by (clamped −
smoothed). Inside the box nothing changes; beyond it the performer walks as on a treadmill
(steps and sway kept, travel removed). The shift is continuous (a moving average through a
clamp), so no frame jumps. Ground truth moves with the body: the rendered depth and the truth
skeleton always agree.
"""

from __future__ import annotations

import numpy as np

__all__ = ["treadmill_offsets"]


def treadmill_offsets(track: np.ndarray, centre: np.ndarray, half_size: np.ndarray, window: int) -> np.ndarray:
    """(T, d) shifts that keep the moving average (over ``window`` frames) of ``track`` (T, d)
    within ``centre ± half_size``."""
    x = np.asarray(track, dtype=np.float64)
    T = len(x)
    w = max(1, min(int(window), T))
    pad = np.concatenate([np.repeat(x[:1], w // 2, axis=0), x, np.repeat(x[-1:], w - 1 - w // 2, axis=0)])
    c = np.cumsum(np.vstack([np.zeros((1, x.shape[1])), pad]), axis=0)
    smooth = (c[w:] - c[:-w]) / w
    clamped = np.clip(smooth, centre - half_size, centre + half_size)
    return clamped - smooth

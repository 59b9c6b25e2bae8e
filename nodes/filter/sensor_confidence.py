"""Sensor confidence as evidence: a joint the tracker itself doubts gets a tighter outlier gate.

NiTE and the Kinect SDK report per-joint confidence (NiTE: 0, 0.5, 1; CAD-60 files: 0 or 1) and keep
moving low-confidence joints by their own prediction, which is often where wrong positions come
from. Rather than discard those joints (they are usually right), :func:`gate_scale` narrows their
gate, from 1 at full confidence down to ``low_scale`` at or below ``threshold``.
"""

from __future__ import annotations

import numpy as np


def gate_scale(confidence: np.ndarray, threshold: float = 0.5, low_scale: float = 0.5) -> np.ndarray:
    c = np.nan_to_num(np.asarray(confidence, dtype=float), nan=0.0)
    t = np.clip((c - threshold) / max(1.0 - threshold, 1e-9), 0.0, 1.0)
    return low_scale + (1.0 - low_scale) * t


def low_confidence(confidence: np.ndarray, threshold: float = 0.5) -> np.ndarray:
    c = np.nan_to_num(np.asarray(confidence, dtype=float), nan=0.0)
    return c < threshold

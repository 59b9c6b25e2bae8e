"""Outlier test against a prediction, scaled by a running robust (Huber-type) estimate of the residual.

Each channel (a joint) keeps a scale ``s``: an exponentially weighted mean of its accepted residuals
``r = |x − x̂|``, each clipped at ``clip × s`` before entering the mean, so a wrong frame that slips
through moves ``s`` by a bounded amount (an M-estimate of scale with Huber's ψ). A sample is rejected
when ``r > clamp(k · s, floor, ceiling)``. The scale follows the motion: fast limbs, whose
prediction is worse, get a wider gate than still ones — unlike a fixed variance threshold, which
confuses fast motion with outliers.
"""

from __future__ import annotations

import numpy as np


class RobustGate:
    def __init__(self, channels: int, k: float = 6.0, floor: float = 0.03, ceiling: float = np.inf,
                 alpha: float = 0.05, clip: float = 3.0, initial_scale: float | None = None):
        if k <= 0 or floor < 0 or not 0 < alpha <= 1 or clip <= 0:
            raise ValueError("RobustGate: need k > 0, floor ≥ 0, 0 < alpha ≤ 1, clip > 0")
        self.k, self.floor, self.ceiling, self.alpha, self.clip = k, floor, ceiling, alpha, clip
        self.initial_scale = floor / k if initial_scale is None else initial_scale
        self.scale = np.full(channels, self.initial_scale)

    def reset(self) -> None:
        self.scale[:] = self.initial_scale

    def thresholds(self) -> np.ndarray:
        return np.minimum(np.maximum(self.k * self.scale, self.floor), self.ceiling)


    def update(self, residual: np.ndarray, accepted: np.ndarray) -> None:
        r = np.minimum(residual, self.clip * self.scale)
        if accepted is True:
            self.scale += self.alpha * (r - self.scale)
        else:
            self.scale += np.where(accepted, self.alpha * (r - self.scale), 0.0)

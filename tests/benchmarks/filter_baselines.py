"""Baselines the filter node is measured against (benchmarks only, not part of the product).

* :class:`KinectHoltFilter` — the Kinect SDK's double-exponential (Holt) joint filter
  (``SkeletonJointsPositionDoubleExponentialFilter``, described in M. Azimi, "Skeletal Joint
  Smoothing White Paper", Microsoft, 2012): a jitter filter that pulls small moves towards the last
  estimate, Holt's level + trend smoothing, a forecast ``prediction`` frames ahead, and a clamp
  that keeps the output within ``max_deviation`` of the raw value. Inferred (low-confidence) joints
  get doubled radii. Presets from ../shared/docs/ALGORITHMS.md §2.
* :class:`OneEuroPositions` — the One Euro filter (Casiez, Roussel & Vogel, CHI 2012) on every
  coordinate, with the reference implementation from PyPI (``OneEuroFilter``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from OneEuroFilter import OneEuroFilter


@dataclass(frozen=True)
class HoltParams:
    smoothing: float
    correction: float
    prediction: float
    jitter_radius: float      # m
    max_deviation: float      # m


HOLT_PRESETS = {
    "default": HoltParams(0.5, 0.5, 0.5, 0.05, 0.04),
    "somewhat_latent": HoltParams(0.5, 0.1, 0.5, 0.1, 0.1),
    "very_smooth": HoltParams(0.7, 0.3, 1.0, 1.0, 1.0),
    "v2": HoltParams(0.25, 0.25, 0.25, 0.03, 0.05),
}


class KinectHoltFilter:
    """Vectorised over joints: ``step(positions (N, 3), confidence (N,)) -> (N, 3)``."""

    def __init__(self, params: HoltParams, inferred_below: float = 0.5):
        self.p = params
        self.inferred_below = inferred_below
        self.frames = 0
        self.raw = self.filtered = self.trend = None

    def step(self, x: np.ndarray, confidence: np.ndarray | None = None) -> np.ndarray:
        p = self.p
        x = np.asarray(x, dtype=float)
        k = np.ones(len(x)) if confidence is None else np.where(np.asarray(confidence) < self.inferred_below, 2.0, 1.0)
        jitter, max_dev = p.jitter_radius * k, p.max_deviation * k
        if self.frames == 0:
            filtered, trend = x.copy(), np.zeros_like(x)
        elif self.frames == 1:
            filtered = 0.5 * (x + self.raw)
            trend = p.correction * (filtered - self.filtered) + (1 - p.correction) * self.trend
        else:
            d = np.linalg.norm(x - self.filtered, axis=1)
            w = np.where(d <= jitter, d / jitter, 1.0)[:, None]
            pre = w * x + (1 - w) * self.filtered
            filtered = (1 - p.smoothing) * pre + p.smoothing * (self.filtered + self.trend)
            trend = p.correction * (filtered - self.filtered) + (1 - p.correction) * self.trend
        predicted = filtered + p.prediction * trend
        d = np.linalg.norm(predicted - x, axis=1)
        over = d > max_dev
        if over.any():
            a = (max_dev / np.maximum(d, 1e-12))[:, None]
            predicted = np.where(over[:, None], a * predicted + (1 - a) * x, predicted)
        self.raw, self.filtered, self.trend = x, filtered, trend
        self.frames += 1
        return predicted


class OneEuroPositions:
    """One ``OneEuroFilter`` per coordinate of every joint, fed the frame stamps."""

    def __init__(self, n_joints: int = 15, rate_hz: float = 30.0, mincutoff: float = 1.0, beta: float = 0.0,
                 dcutoff: float = 1.0):
        self.filters = [OneEuroFilter(rate_hz, mincutoff, beta, dcutoff) for _ in range(n_joints * 3)]

    def step(self, x: np.ndarray, stamp: float) -> np.ndarray:
        flat = np.asarray(x, dtype=float).ravel()
        return np.array([f(v, stamp) for f, v in zip(self.filters, flat)]).reshape(np.shape(x))

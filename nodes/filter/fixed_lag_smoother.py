"""Second-difference least-squares smoothing (Ma, Xu & Liu, §2.3, eq. 3), offline and as a fixed-lag filter.

The paper smooths each channel θ of a take by minimising

    Σ_t m_t (θ̂_t − θ_t)²  +  Δ Σ_t (θ̂_{t−1} − 2 θ̂_t + θ̂_{t+1})²

i.e. solving ``(M + Δ DᵀD) θ̂ = M θ`` with D the (n−2)×n second-difference matrix and M the diagonal of
data weights (1, or 0 for a frame rejected as an outlier). :func:`smooth_offline` solves it over a
whole take (pentadiagonal, banded Cholesky).

Streaming form: over the last W frames, the estimate of the frame L frames back is row ``W−1−L`` of
``(I + Δ DᵀD)⁻¹`` applied to the window — a fixed linear combination of W inputs
(:func:`fixed_lag_weights`), so each frame costs one dot product per channel. Because D annihilates
straight lines, every row reproduces constant and linearly moving signals exactly: the smoother adds
no lag to uniform motion, at any L. :func:`prediction_weights` is the same problem with one extra
frame carrying no data (weight 0), which extrapolates the window one step ahead; it is what a
rejected frame is replaced by. :class:`FixedLagSmoother` keeps the ring buffer.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.linalg import solveh_banded


def second_difference_matrix(n: int) -> np.ndarray:
    """The (n−2)×n matrix D with (Dθ)_t = θ_t − 2θ_{t+1} + θ_{t+2} (empty when n < 3)."""
    d = np.zeros((max(n - 2, 0), n))
    for t in range(n - 2):
        d[t, t:t + 3] = (1.0, -2.0, 1.0)
    return d


def normal_matrix(n: int, delta: float, data_weights: np.ndarray | None = None) -> np.ndarray:
    """``M + Δ DᵀD`` for n frames (M = I unless ``data_weights`` is given)."""
    d = second_difference_matrix(n)
    m = np.ones(n) if data_weights is None else np.asarray(data_weights, dtype=float)
    return np.diag(m) + delta * (d.T @ d)


@lru_cache(maxsize=256)
def _fixed_lag_weights(window: int, lag: int, delta: float) -> np.ndarray:
    a = normal_matrix(window, delta)
    row = np.linalg.solve(a, np.eye(window)[window - 1 - lag])  # A is symmetric: row of A⁻¹
    row.setflags(write=False)
    return row


def fixed_lag_weights(window: int, lag: int, delta: float) -> np.ndarray:
    """Weights (oldest … newest) giving the smoothed value of the frame ``lag`` frames back.

    Row ``window−1−lag`` of ``(I + Δ DᵀD)⁻¹``. Sums to 1 and reproduces straight lines exactly.
    """
    if window < 1 or not 0 <= lag < window:
        raise ValueError(f"need window ≥ 1 and 0 ≤ lag < window, got window={window}, lag={lag}")
    if delta < 0:
        raise ValueError(f"delta must be ≥ 0, got {delta}")
    return _fixed_lag_weights(int(window), int(lag), float(delta))


@lru_cache(maxsize=256)
def _prediction_weights(window: int, delta: float, ahead: int) -> np.ndarray:
    n = window + ahead
    m = np.r_[np.ones(window), np.zeros(ahead)]
    a = normal_matrix(n, max(delta, 1e-9), m)  # Δ = 0 would leave the extra frame undetermined
    # θ̂ = A⁻¹ M θ; the last row of A⁻¹ restricted to the frames that carry data
    row = np.linalg.solve(a, np.eye(n)[n - 1])[:window]
    row.setflags(write=False)
    return row


def prediction_weights(window: int, delta: float, ahead: int = 1) -> np.ndarray:
    """Weights (oldest … newest of ``window`` frames) extrapolating ``ahead`` frames past the newest.

    The eq. 3 problem over ``window + ahead`` frames whose last ``ahead`` carry no data. With one
    frame of history the prediction holds it; with two or more it continues their trend.
    """
    if window < 1 or ahead < 1:
        raise ValueError(f"need window ≥ 1 and ahead ≥ 1, got window={window}, ahead={ahead}")
    if window == 1:
        return np.ones(1)
    return _prediction_weights(int(window), float(delta), int(ahead))


def smooth_offline(x: np.ndarray, delta: float, data_weights: np.ndarray | None = None) -> np.ndarray:
    """The paper's whole-take solve: ``(M + Δ DᵀD) θ̂ = M θ`` for every channel of ``x`` (T, …).

    ``data_weights`` (T,) are 1 for good frames and 0 for rejected ones (their value is then
    interpolated by the second-difference prior). Banded Cholesky, O(T) per channel.
    """
    x = np.asarray(x, dtype=float)
    t = x.shape[0]
    m = np.ones(t) if data_weights is None else np.asarray(data_weights, dtype=float)
    flat = np.where(m[:, None] > 0, x.reshape(t, -1), 0.0)
    if t < 3 or delta == 0:
        return x.copy()
    # upper banded form of DᵀD: diagonals 0, 1, 2
    main = np.full(t, 6.0)
    main[[0, -1]] = 1.0
    main[[1, -2]] = 5.0
    off1 = np.full(t - 1, -4.0)
    off1[[0, -1]] = -2.0
    off2 = np.ones(t - 2)
    ab = np.zeros((3, t))
    ab[2] = m + delta * main
    ab[1, 1:] = delta * off1
    ab[0, 2:] = delta * off2
    out = solveh_banded(ab, m[:, None] * flat, lower=False)
    return out.reshape(x.shape)


class FixedLagSmoother:
    """Ring buffer of the last ``window`` samples of a channel array, smoothed at a fixed lag.

    ``push(x)`` stores a sample and returns the estimate for the sample ``lag`` pushes ago (None
    until that many samples exist); ``predict()`` extrapolates one frame past the newest sample.
    While fewer than ``window`` samples exist, the weights of the shorter window are used.
    ``predict_delta`` (default: ``delta``) is the smoothness weight of the prediction: a smaller one
    follows accelerations more closely at the price of more noise.
    """

    def __init__(self, shape: tuple[int, ...], window: int = 15, lag: int = 4, delta: float = 10.0,
                 predict_delta: float | None = None, rest_delta: float | None = None):
        fixed_lag_weights(window, lag, delta)  # validates
        predict_delta = delta if predict_delta is None else predict_delta
        self.window, self.lag, self.delta = int(window), int(lag), float(delta)
        self.shape = tuple(shape)
        self.buffer = np.zeros((self.window, *self.shape))
        self._flat = self.buffer.reshape(self.window, -1)   # a view: one matrix product per frame
        self.count = 0          # samples pushed since reset
        self.newest = -1        # slot of the newest sample
        w = self.window
        full = fixed_lag_weights(w, lag, delta)
        pred = prediction_weights(w, predict_delta)
        # slot s of the ring holds the sample (s − newest − 1) mod W frames after the oldest
        self._smooth = np.stack([np.roll(full, p + 1) for p in range(w)])
        self._predict = np.stack([np.roll(pred, p + 1) for p in range(w)])
        # before the ring wraps: weights of the shorter window, zero-padded
        self._smooth_short = [None] + [
            np.r_[fixed_lag_weights(n, lag, delta), np.zeros(w - n)] if n > lag else None
            for n in range(1, w + 1)]
        self._predict_short = [None] + [np.r_[prediction_weights(n, predict_delta), np.zeros(w - n)]
                                        for n in range(1, w + 1)]
        self.rest_delta = rest_delta
        if rest_delta is not None:
            # a smoother estimate for channels at rest, and the velocity (per frame) at the lag
            # frame of that smooth trajectory: rows of the same inverse, differenced
            rest = fixed_lag_weights(w, lag, rest_delta)
            k = w - 1 - lag
            inv_rows = [fixed_lag_weights(w, w - 1 - i, rest_delta) for i in (max(k - 1, 0), min(k + 1, w - 1))]
            vel = (inv_rows[1] - inv_rows[0]) / (min(k + 1, w - 1) - max(k - 1, 0))
            self._rest = np.stack([np.roll(rest, p + 1) for p in range(w)])
            self._velocity = np.stack([np.roll(vel, p + 1) for p in range(w)])

    def reset(self) -> None:
        self.count = 0
        self.newest = -1

    def _weights(self, full: np.ndarray, short: list) -> np.ndarray | None:
        if self.count >= self.window:
            return full[self.newest]
        return short[self.count]

    def chronological(self) -> np.ndarray:
        """The stored samples, oldest first (a copy)."""
        n = min(self.count, self.window)
        idx = (self.newest - np.arange(n)[::-1]) % self.window
        return self.buffer[idx]

    def push(self, x: np.ndarray) -> np.ndarray | None:
        self.newest = (self.newest + 1) % self.window
        self.buffer[self.newest] = x
        self.count += 1
        return self.smoothed()

    def smoothed(self) -> np.ndarray | None:
        """The estimate for the sample ``lag`` pushes ago, from the current buffer."""
        w = self._weights(self._smooth, self._smooth_short)
        if w is None:
            return None
        return (w @ self._flat).reshape(self.shape)

    def smoothed_rest(self) -> tuple[np.ndarray, np.ndarray] | None:
        """With ``rest_delta``: the estimate for the lag frame under that (larger) Δ, and the
        velocity of that estimate (per frame). None until the window is full."""
        if self.rest_delta is None or self.count < self.window:
            return None
        rest = (self._rest[self.newest] @ self._flat).reshape(self.shape)
        vel = (self._velocity[self.newest] @ self._flat).reshape(self.shape)
        return rest, vel

    def blend_rest(self, estimate: np.ndarray, rest_speed, blend_gain, rate_hz: float) -> np.ndarray:
        """Speed-adaptive Δ: channels slower than ``rest_speed`` (units per second) take the
        rest estimate, faster than ``rest_speed + 1/blend_gain`` the plain one, linearly between.
        Both estimates keep straight lines exactly, so the blend does too. Without ``rest_delta``
        (or before the window is full) the estimate is returned as it is."""
        rest = self.smoothed_rest()
        if rest is None:
            return estimate
        at_rest, velocity = rest
        speed = np.sqrt(np.einsum("ij,ij->i", velocity, velocity)) * rate_hz
        a = np.minimum(np.maximum((speed - rest_speed) * blend_gain, 0.0), 1.0)[:, None]
        return at_rest + a * (estimate - at_rest)

    def current_prediction_weights(self) -> np.ndarray:
        """The weights, per ring slot, that :meth:`predict` applies now (count must be ≥ 1)."""
        return self._weights(self._predict, self._predict_short)

    def predict(self) -> np.ndarray | None:
        """Extrapolation one frame past the newest sample (None when empty)."""
        if self.count == 0:
            return None
        return (self._weights(self._predict, self._predict_short) @ self._flat).reshape(self.shape)

"""Missing and low-confidence sensor joints: hold or predict them, and say so.

A joint is *invalid* when its position is not finite, absurdly far (> ``max_range`` m) or the
whole frame is zeros (a tracker's "lost" frame); it is *low-confidence* below ``min_confidence``.
Invalid joints are predicted — constant velocity from the last good values for at most
``predict_s`` seconds — then held: nothing better is known. Low-confidence joints, by ``policy``:
``follow`` (default) — follow the sensor's value with a little more smoothing (an exponential
filter of time constant ``follow_tau`` s): trackers keep moving the joints they report at
confidence 0 (NiTE predicts them; CAD-60's move 12 mm/frame median), so a hold would freeze a
foot the performer keeps walking on; ``use`` — the sensor's value as it is; ``predict`` / ``hold``
— as for invalid joints. Flags per sensor point use ``messages.FLAG_*``.
"""

from __future__ import annotations

import numpy as np

import messages as msg

POLICIES = ("follow", "predict", "hold", "use")


class InputGuard:
    def __init__(self, n: int = 15, min_confidence: float = 0.5, policy: str = "follow",
                 predict_s: float = 0.25, max_range: float = 20.0, follow_tau: float = 0.03):
        if policy not in POLICIES:
            raise ValueError(f"policy: expected one of {POLICIES}, got {policy!r}")
        self.min_confidence, self.policy = min_confidence, policy
        self.follow_tau = follow_tau
        self.predict_s, self.max_range = predict_s, max_range
        self.last = np.full((n, 3), np.nan)
        self.velocity = np.zeros((n, 3))
        self.age = np.full(n, np.inf)        # seconds since the last good value
        self._no_flags = np.zeros(n, dtype=np.uint8)

    def _all_good(self, P: np.ndarray, dt: float, confidence) -> np.ndarray:
        """Fast path (every joint good): update velocities and last values."""
        age = self.age + dt
        if np.all(age <= 2.5 * dt):
            self.velocity = 0.5 * self.velocity + 0.5 * (P - self.last) / age[:, None]
        else:
            fresh = age <= 2.5 * dt
            self.velocity[~fresh] = 0.0
            self.velocity[fresh] = 0.5 * self.velocity[fresh] + 0.5 * (P[fresh] - self.last[fresh]) / age[fresh, None]
        self.last = P.copy()
        self.age = np.zeros_like(self.age)
        return P

    def _low_flags(self, confidence) -> np.ndarray:
        return np.where(~(np.asarray(confidence) >= self.min_confidence), msg.FLAG_LOW_CONFIDENCE, 0).astype(np.uint8)

    def reset(self) -> None:
        self.last[:] = np.nan
        self.velocity[:] = 0.0
        self.age[:] = np.inf

    def __call__(self, positions: np.ndarray, confidence: np.ndarray | None, dt: float
                 ) -> tuple[np.ndarray, np.ndarray, bool]:
        """Returns (positions (n, 3) all finite where possible, flags (n,) uint8, usable) —
        ``usable`` is False when some joint has never had a good value."""
        P = np.asarray(positions, dtype=np.float64)
        dt = dt if dt > 0 else 1.0 / 30.0
        if (np.isfinite(P).all() and np.abs(P).max() < self.max_range and P.any()
                and (confidence is None or self.policy == "use"
                     or np.min(confidence) >= self.min_confidence)):
            return self._all_good(P, dt, confidence), self._no_flags if confidence is None or np.min(
                confidence) >= self.min_confidence else self._low_flags(confidence), True
        finite = np.isfinite(P).all(axis=1)
        with np.errstate(invalid="ignore"):
            near = np.where(finite, np.abs(P).max(axis=1), np.inf) < self.max_range
        valid = finite & near
        if not np.any(P[valid]):                      # an all-zero frame: nothing is real
            valid[:] = False
        flags = np.zeros(len(P), dtype=np.uint8)
        flags[~valid] |= msg.FLAG_INVALID_INPUT
        good = valid.copy()
        if confidence is not None:
            conf = np.asarray(confidence, dtype=np.float64)
            low = ~(conf >= self.min_confidence)      # NaN confidence counts as low
            flags[valid & low] |= msg.FLAG_LOW_CONFIDENCE
            if self.policy == "follow":
                follow = valid & low & np.isfinite(self.last).all(axis=1) & (self.age + dt <= 2.5 * dt)
                if follow.any():
                    a = 1.0 - np.exp(-dt / self.follow_tau)
                    P = P.copy()
                    P[follow] = self.last[follow] + a * (P[follow] - self.last[follow])
            elif self.policy != "use":
                good &= ~low
        out = P.copy()
        self.age += dt                                # seconds since each joint's last good value
        fresh = good & (self.age <= 2.5 * dt)         # consecutive good values: update velocity
        self.velocity[fresh] = 0.5 * self.velocity[fresh] + 0.5 * (P[fresh] - self.last[fresh]) / np.maximum(
            self.age[fresh], 1e-6)[:, None]
        self.velocity[good & ~fresh] = 0.0
        self.last[good] = P[good]
        self.age[good] = 0.0
        bad = ~good
        if bad.any():
            known = bad & np.isfinite(self.last).all(axis=1)
            horizon = np.minimum(self.age, self.predict_s)
            if self.policy in ("predict", "follow"):
                out[known] = self.last[known] + self.velocity[known] * horizon[known, None]
                flags[known & (self.age <= self.predict_s)] |= msg.FLAG_PREDICTED
                flags[known & (self.age > self.predict_s)] |= msg.FLAG_HELD
            else:
                out[known] = self.last[known]
                flags[known] |= msg.FLAG_HELD
            # A low-confidence joint that never had a good value: its own value beats nothing.
            first = bad & ~known & valid
            out[first] = P[first]
            if not (known | first)[bad].all():
                return out, flags, False
        return out, flags, True

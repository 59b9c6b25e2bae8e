"""Streaming outlier rejection and fixed-lag smoothing of joint positions (the /skeleton filter).

Per frame, in this order (each step is its own module):

1. joints that are not finite (or exactly zero: "not tracked") are *missing*;
2. the next frame is predicted from the cleaned history (:func:`fixed_lag_smoother.prediction_weights`);
3. left/right limb swaps against that prediction are detected and undone (:mod:`joint_consistency`);
4. each joint's distance to its prediction is tested against a robust running scale
   (:mod:`robust_gate`), its gate narrowed by low sensor confidence (:mod:`sensor_confidence`) and a
   joint at half the gate is also rejected when one of its bones changed length
   (:class:`joint_consistency.BoneLengths`); when most joints fail, the whole frame is rejected;
5. rejected and missing joints are replaced by the prediction and flagged. Decisions are revised
   while the frames are still inside the lag: a rejection run that began with a moderate jump
   (< ``soft_z`` gates) and whose measurements continue smoothly was real motion and is taken back;
   a take-back is itself reverted when the joint then jumps back to its old track (a wrong burst:
   rigid snaps look smooth until they end); a joint rejected for more than ``max_rejected``
   frames in a row is re-acquired from its measurements (the history was wrong); a swap that
   persists that long is accepted as the true labelling;
6. the cleaned frame enters the fixed-lag smoother (eq. 3), which emits the frame ``lag`` back;
   joints moving slower than ``rest_speed`` get a larger Δ (``rest_delta``), faster than
   ``motion_speed`` the plain Δ, blended in between (both estimates are exact for uniform motion,
   so the blend adds no lag to it; the speed is the slope of the smoother trajectory). Not at
   lags 0 and 1, where the estimate is an extrapolation that a large Δ would bend on curves.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from messages.joint_sets import NITE15_BONES, NITE15_MIRROR
from messages.types import FLAG_INVALID_INPUT, FLAG_LOW_CONFIDENCE, FLAG_OUTLIER, FLAG_PREDICTED

from .fixed_lag_smoother import FixedLagSmoother, prediction_weights
from .lag_window import LagWindow
from .joint_consistency import BoneLengths, crossed_limbs, detect_swaps, unswap
from .robust_gate import RobustGate
from .sensor_confidence import gate_scale


@dataclass
class SkeletonFilterConfig:
    window: int = 15
    lag: int = 4
    delta: float = 1.0
    predict_delta: float = 0.5     # smoothness of the one-step prediction the gate compares with
    warmup: int = 3                # frames after a reset during which the gate is ``warmup_scale`` wider
    warmup_scale: float = 5.0
    gate_k: float = 6.0            # gate = k × robust residual scale …
    gate_floor: float = 0.06       # … but never below this (m)
    gate_initial: float = 0.15     # the gate before the scale has been learnt (m)
    gate_alpha: float = 0.05       # learning rate of the robust scale
    bone_tolerance: float = 0.5    # relative bone-length change that makes a half-gate joint an outlier
    swap_ratio: float = 0.25       # a swap must cut the squared residual to this fraction
    frame_reject_fraction: float = 0.5  # this fraction of joints rejected → the whole frame is
    max_rejected: int = 5          # consecutive rejections before a joint is re-acquired
    gate_growth: float = 0.5       # the gate widens by this fraction per frame already rejected
    soft_z: float = 3.0            # a rejection run that began below this many gates may be taken back
    confidence_threshold: float = 0.5
    rest_delta: float | None = 40.0  # Δ for joints at rest (None: Δ everywhere) …
    rest_speed: float = 0.1        # … below this speed (m/s); plain Δ above ``motion_speed``,
    motion_speed: float = 0.3      # blended in between
    rate_hz: float = 30.0
    smooth: bool = True            # False: outlier rejection only (lag 0, no smoothing)
    reject_outliers: bool = True   # False: smoothing only


@dataclass
class FilteredSkeleton:
    positions: np.ndarray     # (N, 3) float64
    confidence: np.ndarray    # (N,)
    joint_flags: np.ndarray   # (N,) uint8
    flags: int
    tag: Any                  # what was passed to step() with this frame (e.g. its message)


class SkeletonFilter(LagWindow):
    def __init__(self, config: SkeletonFilterConfig | None = None, n_joints: int = 15,
                 bones=NITE15_BONES, mirror=NITE15_MIRROR):
        self.cfg = c = config or SkeletonFilterConfig()
        lag = c.lag if c.smooth else 0
        super().__init__(FixedLagSmoother((n_joints, 3), c.window, lag, c.delta if c.smooth else 0.0,
                                          c.predict_delta,
                                          c.rest_delta if c.smooth and c.rest_delta and lag >= 2 else None),
                         n_joints, (n_joints, 3), lag, c.max_rejected)
        self.gate = RobustGate(n_joints, k=c.gate_k, floor=c.gate_floor, alpha=c.gate_alpha,
                               initial_scale=c.gate_initial / c.gate_k)
        self.bones = BoneLengths(bones, n_joints)
        self.mirror = mirror
        self.rejected_run = np.zeros(n_joints, dtype=int)
        self._none = np.zeros(n_joints, dtype=bool)
        self._blend_gain = 1.0 / max(c.motion_speed - c.rest_speed, 1e-9)
        self._takeback: dict[int, tuple[int, np.ndarray]] = {}   # joint → (first frame of run, history before it)
        self._all = np.ones(n_joints, dtype=bool)
        self.entry_z = np.zeros(n_joints)   # residual / gate at the first frame of the current rejected run

    def reset(self) -> None:
        self._reset_window()
        self.gate.reset()
        self.bones.reset()
        self.rejected_run[:] = 0
        self._takeback.clear()

    def step(self, positions: np.ndarray, confidence: np.ndarray | None = None, tag: Any = None,
             flags: int = 0) -> FilteredSkeleton | None:
        """Filter one frame; return the filtered frame ``lag`` frames back, if there is one."""
        x = np.asarray(positions, dtype=float)
        n = self.n
        if confidence is None:
            conf = np.ones(n)
        else:
            conf = np.asarray(confidence, dtype=float)
            if not conf.min() >= 0.0:       # NaN or negative
                conf = np.where(conf >= 0.0, conf, 0.0)
        jflags = np.zeros(n, dtype=np.uint8)
        if np.isfinite(x).all() and x.any(axis=1).all():
            missing = self._none
        else:
            missing = ~np.isfinite(x).all(axis=1) | ~np.nan_to_num(x).any(axis=1)
            jflags[missing] |= FLAG_INVALID_INPUT | FLAG_PREDICTED
        low = conf < self.cfg.confidence_threshold   # conf is finite here
        if low.any():
            jflags[low] |= FLAG_LOW_CONFIDENCE
        predicted = self.smoother.predict()
        if predicted is None:
            if missing.all():
                return None  # nothing to start from: the caller counts the dropped frame
            x = np.where(missing[:, None], x[~missing].mean(axis=0), x)
            crossed = crossed_limbs(x, mirror=self.mirror) if self.cfg.reject_outliers else []
            if len(crossed):
                x = unswap(x, crossed, self.mirror)
                jflags[np.r_[crossed, np.asarray(self.mirror)[crossed]]] |= FLAG_OUTLIER
            cleaned, rejected = x, np.zeros(n, dtype=bool)
            self._last_measured = x
        else:
            if missing is not self._none:
                x = np.where(missing[:, None], predicted, x)
            if self.cfg.reject_outliers:
                cleaned, rejected = self._reject(x, predicted, conf, missing, jflags)
            else:
                cleaned, rejected = x, self._none
                self._last_measured = x
        if rejected is not self._none or missing is not self._none:
            if (jflags & FLAG_OUTLIER).any():
                flags |= FLAG_OUTLIER
            if missing.any():
                flags |= FLAG_INVALID_INPUT
            if rejected.any() or missing.any():
                flags |= FLAG_PREDICTED
                conf = np.where(rejected | missing, 0.0, conf)
        return self._push(cleaned, jflags, flags, tag, real=True, confidence=conf)

    def _reject(self, x, predicted, conf, missing, jflags):
        cfg, n = self.cfg, self.n
        self._last_measured = x
        if missing is self._none and not self.rejected_run.any() and self.smoother.count >= cfg.warmup:
            # the common case, kept to a few array operations: every joint well inside its gate
            d = x - predicted
            residual = np.sqrt(np.einsum("ij,ij->i", d, d))
            gate = self.gate.thresholds()
            if conf.min() < 1.0:
                gate = gate * gate_scale(conf, cfg.confidence_threshold)
            if (residual < 0.5 * gate).all():
                self.gate.update(residual, True)
                if self.smoother.count % 4 == 0:   # bone lengths change slowly: sample them
                    self.bones.update(x, self._all)
                return x, self._none
        mirror = np.asarray(self.mirror)
        swap_mask = np.zeros(n, dtype=bool)
        swapped = detect_swaps(x, predicted, ratio=cfg.swap_ratio, min_cost=cfg.gate_floor ** 2, mirror=mirror)
        if swapped.size:
            both = np.r_[swapped, mirror[swapped]]
            if (self.rejected_run[both] >= cfg.max_rejected).any():
                # "swapped" for too long: the labelling is right and the history was wrong
                self._restore_measurements(both)
                self.rejected_run[both] = 0
                predicted = predicted.copy()
                predicted[both] = self.smoother.predict()[both]
            else:
                x = unswap(x, swapped, mirror)
                swap_mask[both] = True
                jflags[both] |= FLAG_OUTLIER
        residual = np.linalg.norm(x - predicted, axis=1)
        # the prediction gets less certain with every frame it had to bridge
        base_gate = self.gate.thresholds() * gate_scale(conf, cfg.confidence_threshold)
        gate = base_gate * (1.0 + cfg.gate_growth * self.rejected_run)
        if self.smoother.count < cfg.warmup:
            gate = gate * cfg.warmup_scale
        z = residual / gate
        bone_dev = self.bones.joint_deviation(x)
        rejected = ~missing & ((z > 1.0) | ((z > 0.5) & (bone_dev > cfg.bone_tolerance)))
        # a run that began with a small jump, and whose measurements since form a smooth track with
        # the history before it, was real motion: take it back (what is not yet emitted is mended)
        running = (self.rejected_run > 0) & ~swap_mask & (self.entry_z < cfg.soft_z)
        if running.any():
            alternative = self._prediction_with_measurements(predicted)
            back = running & (np.linalg.norm(x - alternative, axis=1) < base_gate)
            if back.any():
                for j in np.flatnonzero(back):
                    self._remember_takeback(j)
                    self._restore_measurements(np.array([j]), span=int(self.rejected_run[j]), rebuild=False)
                rejected &= ~back
                self.rejected_run[back] = 0
        # … and a take-back that was wrong shows when the joint jumps back to the track it had before
        if self._takeback:
            self._check_takebacks(x, rejected, base_gate)
        if rejected.sum() >= cfg.frame_reject_fraction * (~missing).sum():
            rejected = ~missing
        reacquire = rejected & (self.rejected_run >= cfg.max_rejected)
        rejected &= ~reacquire
        self.entry_z = np.where(rejected & (self.rejected_run == 0), z, self.entry_z)
        self.rejected_run = np.where(rejected | swap_mask, self.rejected_run + 1, 0)
        accepted = ~rejected & ~missing
        self.gate.update(residual, accepted & ~reacquire)
        if reacquire.any():
            self._restore_measurements(reacquire)
            self.gate.scale[reacquire] = max(self.gate.initial_scale, float(np.median(self.gate.scale)))
        cleaned = np.where((rejected | missing)[:, None], predicted, x)
        self.bones.update(cleaned, accepted)
        jflags[rejected] |= FLAG_OUTLIER | FLAG_PREDICTED
        return cleaned, rejected

    def _remember_takeback(self, j: int) -> None:
        """Keep joint ``j``'s history from before its rejected run, in case the take-back was wrong."""
        s = self.smoother
        run = int(self.rejected_run[j])
        hist = s.chronological()[:, j]
        if len(hist) - run >= 2:
            self._takeback[j] = (s.count - run, hist[:len(hist) - run].copy())

    def _check_takebacks(self, x: np.ndarray, rejected: np.ndarray, base_gate: np.ndarray) -> None:
        s, cfg = self.smoother, self.cfg
        t = s.count                                    # index of the frame being filtered
        for j, (start, hist) in list(self._takeback.items()):
            ahead = t - start + 1                      # frames past the end of ``hist``
            if ahead > 2 * cfg.max_rejected + 1:
                del self._takeback[j]
                continue
            if not rejected[j]:
                continue
            back = prediction_weights(len(hist), cfg.predict_delta, ahead) @ hist
            if np.linalg.norm(x[j] - back) >= base_gate[j] * (1.0 + cfg.gate_growth * (ahead - 1)):
                continue
            # the old track it is: frames start … t−1 of joint j were wrong after all
            for f in range(start, t):
                age = t - 1 - f
                slot = (s.newest - age) % s.window
                if age < min(s.count, s.window) and self._real[slot]:
                    s.buffer[slot, j] = prediction_weights(len(hist), cfg.predict_delta, f - start + 1) @ hist
                    self._flags[slot, j] |= FLAG_OUTLIER | FLAG_PREDICTED
                    self._frame_flags[slot] |= FLAG_OUTLIER | FLAG_PREDICTED
            rejected[j] = False
            self.rejected_run[j] = 0
            del self._takeback[j]

    def _prediction_with_measurements(self, predicted: np.ndarray) -> np.ndarray:
        """The one-step prediction had each joint's current rejected run been accepted as measured."""
        s = self.smoother
        age = (s.newest - np.arange(s.window)) % s.window
        in_run = (age[:, None] < self.rejected_run[None, :]) & self._real[:, None]
        diff = np.where(in_run[:, :, None], self._measured - s.buffer, 0.0)
        return predicted + np.tensordot(s.current_prediction_weights(), diff, axes=1)

    def _emit(self, out: np.ndarray, slot: int) -> FilteredSkeleton:
        out = self.smoother.blend_rest(out, self.cfg.rest_speed, self._blend_gain, self.cfg.rate_hz)
        return FilteredSkeleton(out, self._confidence[slot].copy(), self._flags[slot].copy(),
                                int(self._frame_flags[slot]), self._tags[slot])

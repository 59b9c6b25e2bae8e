"""Streaming outlier rejection and fixed-lag smoothing of joint rotations and root translation (/pose).

Rotations are filtered in a local chart (:mod:`quaternion_chart`): each joint's rotations are rotation
vectors around a per-joint anchor, which moves to the newest sample whenever that sample is more than
``reanchor_angle`` from it (the window is re-expressed in the new chart). Root translation is a
plain 3-vector channel. Each frame:

1. quaternions that are not finite or have a norm far from 1 are *invalid*: not finite / near zero →
   missing (predicted); otherwise normalised and flagged ``FLAG_INVALID_INPUT``;
2. the next frame is predicted from the cleaned history (eq. 3 with one extra data-free frame);
3. each joint's angular distance to its prediction (and the root's distance, in metres) is tested
   against a robust running scale (:mod:`robust_gate`); most joints failing rejects the frame;
4. rejected / missing channels are replaced by the prediction and flagged; a channel rejected more
   than ``max_rejected`` frames in a row was right after all: it is re-acquired, with its
   measurements of those frames put back into the history;
5. the cleaned frame enters the fixed-lag smoother, which emits the frame ``lag`` back, with the
   same speed-adaptive Δ as the skeleton filter (a larger Δ for channels at rest, lag ≥ 2).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from messages.types import FLAG_INVALID_INPUT, FLAG_OUTLIER, FLAG_PREDICTED

from . import quaternion_chart as qc
from .fixed_lag_smoother import FixedLagSmoother
from .lag_window import LagWindow
from .robust_gate import RobustGate


@dataclass
class PoseFilterConfig:
    window: int = 15
    lag: int = 4
    delta: float = 1.0
    predict_delta: float = 0.5
    gate_k: float = 6.0
    gate_floor_rad: float = 0.35       # ≈ 20°
    gate_floor_m: float = 0.05
    frame_reject_fraction: float = 0.5
    max_rejected: int = 5
    warmup: int = 3
    warmup_scale: float = 5.0
    norm_tolerance: float = 1e-3       # |‖q‖ − 1| above this is flagged as invalid input
    reanchor_angle: float = 0.8        # rad from the anchor before the chart is moved
    rest_delta: float | None = 40.0    # Δ for channels at rest (None: Δ everywhere) …
    rest_speed_rad: float = 0.3        # … rotations slower than this (rad/s) …
    motion_speed_rad: float = 1.0      # … plain Δ above this, blended in between
    rest_speed_m: float = 0.2          # the same for root translation (m/s)
    motion_speed_m: float = 0.5
    rate_hz: float = 30.0
    smooth: bool = True
    reject_outliers: bool = True   # False: smoothing only


@dataclass
class FilteredPose:
    rotations: np.ndarray       # (J, 4) unit quaternions w, x, y, z
    root_translation: np.ndarray  # (3,)
    joint_flags: np.ndarray     # (J,) uint8
    flags: int
    tag: Any


class PoseFilter(LagWindow):
    def __init__(self, n_joints: int, config: PoseFilterConfig | None = None):
        self.cfg = c = config or PoseFilterConfig()
        lag = c.lag if c.smooth else 0
        # channels 0..J−1: chart vectors of the rotations; channel J: root translation
        super().__init__(FixedLagSmoother((n_joints + 1, 3), c.window, lag, c.delta if c.smooth else 0.0,
                                          c.predict_delta, c.rest_delta if c.smooth and c.rest_delta and lag >= 2
                                          else None), n_joints, (n_joints + 1, 3), lag, c.max_rejected)
        self._rest_speed = np.r_[np.full(n_joints, c.rest_speed_rad), c.rest_speed_m]
        self._blend_gain = 1.0 / np.maximum(np.r_[np.full(n_joints, c.motion_speed_rad), c.motion_speed_m]
                                            - self._rest_speed, 1e-9)
        self.chart: qc.LocalChart | None = None
        self.gate = RobustGate(n_joints + 1, k=c.gate_k, floor=c.gate_floor_rad)
        self.gate.floor = np.r_[np.full(n_joints, c.gate_floor_rad), c.gate_floor_m]
        self.gate.initial_scale = self.gate.floor / c.gate_k
        self.gate.reset()
        self.rejected_run = np.zeros(n_joints + 1, dtype=int)

    def reset(self) -> None:
        self._reset_window()
        self.gate.reset()
        self.chart = None
        self.rejected_run[:] = 0

    def step(self, rotations: np.ndarray, root_translation: np.ndarray, tag: Any = None,
             flags: int = 0) -> FilteredPose | None:
        cfg, n = self.cfg, self.n
        q = np.asarray(rotations, dtype=float)
        t = np.asarray(root_translation, dtype=float)
        jflags = np.zeros(n, dtype=np.uint8)
        norm = np.sqrt(np.einsum("ij,ij->i", q, q))
        if np.abs(norm - 1.0).max() <= cfg.norm_tolerance:     # also False for NaN / inf
            missing = off_unit = None
        else:
            with np.errstate(invalid="ignore"):
                missing = ~np.isfinite(norm) | (norm < 1e-6)
                off_unit = ~missing & (np.abs(norm - 1.0) > cfg.norm_tolerance)
            jflags[missing] |= FLAG_INVALID_INPUT | FLAG_PREDICTED
            jflags[off_unit] |= FLAG_INVALID_INPUT
            flags |= FLAG_INVALID_INPUT
            q = np.where(missing[:, None], (1.0, 0.0, 0.0, 0.0), q / np.where(missing, 1.0, norm)[:, None])
        t_missing = not np.isfinite(t).all()
        if t_missing:
            flags |= FLAG_INVALID_INPUT
        if self.chart is None:
            if missing is not None and missing.all():
                return None
            self.chart = qc.LocalChart(q)
        x = np.empty((n + 1, 3))
        x[:n] = self.chart.to_chart(q)
        x[n] = 0.0 if t_missing else t
        if missing is None and not t_missing:
            chan_missing = None
        else:
            chan_missing = np.zeros(n + 1, dtype=bool)
            if missing is not None:
                chan_missing[:n] = missing
            chan_missing[n] = t_missing
        predicted = self.smoother.predict()
        if predicted is not None and chan_missing is not None:
            x[chan_missing] = predicted[chan_missing]
        rejected = None
        if predicted is None or not cfg.reject_outliers:
            cleaned = x
        else:
            d = x - predicted
            residual = np.sqrt(np.einsum("ij,ij->i", d, d))
            gate = self.gate.thresholds()
            if self.smoother.count < cfg.warmup:
                gate = gate * cfg.warmup_scale
            if chan_missing is None and (residual <= gate).all() and not self.rejected_run.any():
                self.gate.update(residual, True)       # the common case: a few operations
                cleaned = x
            else:
                cleaned, rejected = self._reject(x, predicted, residual, gate, chan_missing)
        if rejected is not None and rejected.any():
            jflags[rejected[:n]] |= FLAG_OUTLIER | FLAG_PREDICTED
            flags |= FLAG_OUTLIER | FLAG_PREDICTED
        if chan_missing is not None and chan_missing.any():
            flags |= FLAG_PREDICTED
        self._last_measured = x
        out = self._push(cleaned, jflags, flags, tag, real=True)
        self._maybe_reanchor(cleaned)
        return out

    def _reject(self, x, predicted, residual, gate, chan_missing):
        cfg, n = self.cfg, self.n
        if chan_missing is None:
            chan_missing = np.zeros(n + 1, dtype=bool)
        rejected = ~chan_missing & (residual > gate)
        rot_valid = ~chan_missing[:n]
        if rejected[:n].sum() >= cfg.frame_reject_fraction * max(rot_valid.sum(), 1):
            rejected = ~chan_missing
        reacquire = rejected & (self.rejected_run >= cfg.max_rejected)
        rejected &= ~reacquire
        self.rejected_run = np.where(rejected, self.rejected_run + 1, 0)
        self.gate.update(residual, ~rejected & ~chan_missing & ~reacquire)
        if reacquire.any():
            self._restore_measurements(reacquire)
            self.gate.scale[reacquire] = np.maximum(residual[reacquire] / cfg.gate_k,
                                                    self.gate.initial_scale[reacquire])
        return np.where((rejected | chan_missing)[:, None], predicted, x), rejected

    def _maybe_reanchor(self, cleaned: np.ndarray) -> None:
        n = self.n
        v = cleaned[:n]
        far = np.einsum("ij,ij->i", v, v) > self.cfg.reanchor_angle ** 2
        if far.any():
            new = self.chart.anchors.copy()
            new[far] = self.chart.from_chart(cleaned[:n])[far]
            self.chart.reanchor(far, new, self.smoother.buffer[:, :n], self._measured[:, :n])

    def _restore_measurements(self, channels: np.ndarray, span: int | None = None, rebuild: bool = True,
                              keep_frame_flag: bool | None = None) -> None:
        """:meth:`LagWindow._restore_measurements`; restoring the root keeps the frame's outlier flag."""
        super()._restore_measurements(channels, span, rebuild,
                                      bool(channels[self.n]) if keep_frame_flag is None else keep_frame_flag)

    def _emit(self, out: np.ndarray, slot: int) -> FilteredPose:
        # speed-adaptive Δ (rad/s for rotations, m/s for the root)
        out = self.smoother.blend_rest(out, self._rest_speed, self._blend_gain, self.cfg.rate_hz)
        rot = self.chart.from_chart(out[:self.n])
        return FilteredPose(rot, out[self.n].copy(), self._flags[slot].copy(),
                            int(self._frame_flags[slot]), self._tags[slot])

    def _after_fill(self, predicted: np.ndarray) -> None:
        self._maybe_reanchor(predicted)

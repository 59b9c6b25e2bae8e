"""The filters a filter node runs, built from its parameters — one place for that mapping, shared
by the node, the offline export chain and the benchmarks (so an offline run filters exactly as the
graph does)."""

from __future__ import annotations

import numpy as np

from .pose_filter import PoseFilter, PoseFilterConfig
from .skeleton_filter import SkeletonFilter, SkeletonFilterConfig


def skeleton_filter_from_params(p) -> SkeletonFilter:
    """The /skeleton filter a node with parameters ``p`` runs (benchmarks build the same one)."""
    return SkeletonFilter(SkeletonFilterConfig(
        window=p.window, lag=p.lag, delta=p.delta, predict_delta=p.predict_delta, smooth=p.smooth,
        reject_outliers=p.reject_outliers, gate_k=p.gate_k, gate_floor=p.gate_floor,
        gate_initial=max(p.gate_initial, p.gate_floor),
        max_rejected=p.max_rejected, confidence_threshold=p.confidence_threshold,
        rest_delta=p.rest_delta or None, rest_speed=p.rest_speed,
        motion_speed=max(p.motion_speed, p.rest_speed + 1e-6), rate_hz=p.rate or 30.0))


def pose_filter_from_params(p, n_joints: int) -> PoseFilter:
    """The /pose filter a node with parameters ``p`` runs for a rig of ``n_joints``."""
    return PoseFilter(n_joints, PoseFilterConfig(
        window=p.window, lag=p.lag, delta=p.delta, predict_delta=p.predict_delta, smooth=p.smooth,
        reject_outliers=p.reject_outliers, gate_k=p.gate_k,
        gate_floor_rad=np.radians(p.gate_floor_deg), gate_floor_m=p.gate_floor,
        max_rejected=p.max_rejected))

"""Outlier rejection and smoothing of joint streams (Ma, Xu & Liu §2.3), as plain functions and
small streaming state machines over numpy arrays.

* :mod:`.fixed_lag_smoother` — eq. 3 offline and as a fixed-lag filter (one row of (I + Δ DᵀD)⁻¹);
* :mod:`.quaternion_chart` — rotations as rotation vectors in a local chart (no Euler angles);
* :mod:`.robust_gate` — residual against a prediction, scaled by a robust running estimate;
* :mod:`.joint_consistency` — bone lengths and left/right limb swaps;
* :mod:`.sensor_confidence` — the sensor's own confidence narrows the gate;
* :mod:`.stream_clock` — duplicates, time going backwards, gaps;
* :mod:`.skeleton_filter` / :mod:`.pose_filter` — the per-frame pipelines the filter node runs.
"""

from .fixed_lag_smoother import FixedLagSmoother, fixed_lag_weights, prediction_weights, smooth_offline
from .pose_filter import FilteredPose, PoseFilter, PoseFilterConfig
from .skeleton_filter import FilteredSkeleton, SkeletonFilter, SkeletonFilterConfig
from .stream_clock import ClockDecision, StreamClock

__all__ = ["FixedLagSmoother", "fixed_lag_weights", "prediction_weights", "smooth_offline",
           "FilteredPose", "PoseFilter", "PoseFilterConfig", "FilteredSkeleton", "SkeletonFilter",
           "SkeletonFilterConfig", "ClockDecision", "StreamClock"]

"""Filter node: reject wrong frames and smooth joint streams with a small, fixed lag (paper §2.3).

``input: skeleton`` (default, what the shipped graphs run: ``node: filter`` with no parameters is
their ``clean`` node) filters ``/skeleton`` → ``/skeleton/filtered`` (positions, with limb-swap and
bone-length checks, per-joint flags in Skeleton v2's ``joint_flags``) before retarget, where wrong
frames are easiest to see; ``input: pose`` filters ``/pose/raw`` → ``/pose`` (rotations in a local
chart, root translation) for graphs that want to filter rotations instead. Remap the topics to chain instances differently. The output of frame *t* is published
when frame *t + lag* arrives, with frame *t*'s stamp. The math is in :mod:`nodes.filter`.
"""

from __future__ import annotations

import time
from collections import Counter

import numpy as np

import messages as msg
from messages.joint_sets import NITE15, NITE15_JOINTS
from nodes.errors import UserError
from nodes.filter import StreamClock
from nodes.filter.from_params import pose_filter_from_params, skeleton_filter_from_params
from nodes.runtime import Node, Parameter


class FilterNode(Node):
    """Outlier rejection + fixed-lag smoothing of /pose/raw → /pose (or /skeleton → /skeleton/filtered)."""

    parameters = [
        Parameter("input", str, "skeleton", choices=("pose", "skeleton"),
                  description="pose: /pose/raw → /pose; skeleton: /skeleton → /skeleton/filtered"),
        Parameter("window", int, 15, range=(3, 301), description="smoothing window W (frames)"),
        Parameter("lag", int, 4, range=(0, 300), description="frames of delay L (< window); 0 = no delay"),
        Parameter("delta", float, 1.0, range=(0.0, 1e6), description="second-difference weight Δ of eq. 3"),
        Parameter("predict_delta", float, 0.5, range=(1e-3, 1e6),
                  description="Δ of the one-step prediction that outliers are tested against"),
        Parameter("rest_delta", float, 40.0, range=(0.0, 1e6),
                  description="skeleton: Δ for joints at rest (0: the same Δ everywhere)"),
        Parameter("rest_speed", float, 0.1, range=(0.0, 100.0),
                  description="skeleton: below this speed (m/s) a joint is at rest"),
        Parameter("motion_speed", float, 0.3, range=(0.0, 100.0),
                  description="skeleton: above this speed (m/s) the plain Δ applies"),
        Parameter("smooth", bool, True, description="false: outlier rejection only, no delay"),
        Parameter("reject_outliers", bool, True, description="false: smoothing only"),
        Parameter("gate_k", float, 6.0, range=(0.5, 1e3),
                  description="reject when the distance to the prediction exceeds k × its robust scale"),
        Parameter("gate_floor", float, 0.06, range=(0.0, 10.0),
                  description="smallest rejection distance: metres (skeleton, root translation)"),
        Parameter("gate_initial", float, 0.15, range=(0.0, 10.0),
                  description="skeleton: rejection distance (m) before the per-joint scale is learnt"),
        Parameter("gate_floor_deg", float, 20.0, range=(0.0, 180.0),
                  description="smallest rejection angle of a joint rotation (pose), degrees"),
        Parameter("max_rejected", int, 5, range=(1, 1000),
                  description="consecutive rejections after which a joint is re-acquired"),
        Parameter("confidence_threshold", float, 0.5, range=(0.0, 1.0),
                  description="skeleton: below this confidence a joint's gate is halved"),
        Parameter("predicted_confidence", float, 0.5, range=(0.0, 1.0),
                  description="skeleton: confidence published for joints the filter predicted "
                              "(NiTE's 0.5 = estimated; the retarget trusts ≥ its min_confidence 0.5)"),
        Parameter("rate", float, 0.0, range=(0.0, 1000.0),
                  description="nominal input rate in Hz for gap detection (0: estimate from stamps)"),
        Parameter("max_gap", int, 10, range=(0, 1000),
                  description="missing frames filled by prediction; a longer gap restarts the filter"),
        Parameter("idle_flush", float, 0.5, range=(0.0, 3600.0),
                  description="after this long without input (s), emit the frames held back by the lag "
                              "(the end of a take is not lost); 0 = never"),
    ]

    def setup(self) -> None:
        p = self.params
        if p.lag >= p.window:
            raise UserError(f"node '{self.name}': parameter 'lag': expected < window ({p.window}), got {p.lag}")
        self.clock = StreamClock(p.rate, p.max_gap)
        self.filter = None
        self.counts: Counter[str] = Counter()
        self.dropped: Counter[str] = Counter()
        self._compute = np.zeros(256)
        self._frames = 0
        self._last_warning = 0.0
        if p.input == "pose":
            self.pub = self.publisher("/pose", msg.Pose)
            self.subscribe("/pose/raw", msg.Pose, self.on_pose, queue=100)
        else:
            self.pub = self.publisher("/skeleton/filtered", msg.Skeleton)
            self.subscribe("/skeleton", msg.Skeleton, self.on_skeleton, queue=100)
        self.diagnostics_extra["filter"] = {"frames": 0}
        self._last_input = time.monotonic()
        if p.idle_flush > 0:
            self.timer(min(0.1, p.idle_flush), self._flush_when_idle)
        self.log.info("filtering %s: window %d, lag %d (%.0f ms at 30 Hz), delta %g",
                      p.input, p.window, p.lag if p.smooth else 0, (p.lag if p.smooth else 0) * 1000 / 30, p.delta)

    # ------------------------------------------------------------------ callbacks
    def on_pose(self, m: msg.Pose) -> None:
        key = (m.rig, len(m.rotations))
        if self.filter is None or self._key != key:
            self._flush()
            self.filter = pose_filter_from_params(self.params, len(m.rotations))
            self._key = key
            self.clock.reset()
        self._handle(m, lambda flags: self.filter.step(m.rotations, m.root_translation, tag=m, flags=flags))

    def on_skeleton(self, m: msg.Skeleton) -> None:
        if m.joint_set != NITE15 or len(m.positions) != len(NITE15_JOINTS):
            self._drop(f"joint set {m.joint_set!r} with {len(m.positions)} joints (expected {NITE15})")
            return
        if self.filter is None:
            self.filter = skeleton_filter_from_params(self.params)
        self._handle(m, lambda flags: self.filter.step(m.positions, m.confidence, tag=m, flags=flags))

    # ------------------------------------------------------------------ shared path
    def _handle(self, m, step) -> None:
        t0 = time.perf_counter()
        self._last_input = time.monotonic()
        d = self.clock.observe(m.stamp, m.seq, m.publisher)
        if d.action == "drop":
            self._drop(d.reason)
            return
        if d.action == "reset":
            self.counts["resets"] += 1
            self._warn("restarting the filter: %s", d.reason)
            self._flush()
            self.filter.reset()
        elif d.missing:
            self.counts["gap_frames"] += d.missing
            for out in self.filter.fill(d.missing):
                self._publish(out)
        out = step(d.flags)
        if out is None and self.filter.smoother.count == 0:
            self._drop("no usable joint to start from")
            return
        if out is not None:
            self._publish(out)
        self._frames += 1
        self._compute[self._frames % len(self._compute)] = time.perf_counter() - t0

    def _publish(self, out) -> None:
        src = out.tag
        flags = out.flags | int(getattr(src, "flags", 0))
        if flags & msg.FLAG_OUTLIER:
            self.counts["outlier_frames"] += 1
        if isinstance(src, msg.Pose):
            jf = out.joint_flags | src.joint_flags
            self.pub.publish(msg.Pose(rig=src.rig, rotations=out.rotations.astype(np.float32),
                                      root_translation=out.root_translation.astype(np.float32),
                                      joint_flags=jf, flags=flags, stamp=src.stamp))
        else:
            predicted = (out.joint_flags & msg.FLAG_PREDICTED).astype(bool)
            conf = np.where(predicted, self.params.predicted_confidence, src.confidence).astype(np.float32)
            jf = out.joint_flags if src.joint_flags is None else out.joint_flags | src.joint_flags
            self.pub.publish(msg.Skeleton(joint_set=src.joint_set, user_id=src.user_id,
                                          positions=out.positions.astype(np.float32), confidence=conf,
                                          joint_flags=jf.astype(np.uint8), stamp=src.stamp))
        self.counts["published"] += 1
        self.counts["predicted_joints"] += int((out.joint_flags & msg.FLAG_PREDICTED).astype(bool).sum())
        self._update_diagnostics()

    def _update_diagnostics(self) -> None:
        n = min(self._frames, len(self._compute))
        self.diagnostics_extra["filter"] = {
            **self.counts, "dropped": dict(self.dropped),
            "compute_ms_median": float(np.median(self._compute[:max(n, 1)]) * 1e3)}

    def _flush_when_idle(self) -> None:
        if (self.filter is not None and self.filter.pending
                and time.monotonic() - self._last_input > self.params.idle_flush):
            self.counts["idle_flushes"] += 1
            self._flush()
            self.filter.reset()  # whatever comes next is a new stream
            self.clock.reset()

    def _flush(self) -> None:
        if self.filter is not None:
            for out in self.filter.flush():
                self._publish(out)

    def _drop(self, reason: str) -> None:
        self.dropped[reason.split(" by ")[0]] += 1
        self._update_diagnostics()
        self._warn("dropped a frame: %s (%d dropped so far)", reason, sum(self.dropped.values()))

    def _warn(self, fmt: str, *args) -> None:
        now = time.monotonic()
        if now - self._last_warning > 1.0:  # once per burst
            self.log.warning(fmt, *args)
            self._last_warning = now

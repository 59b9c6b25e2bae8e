"""tracker: /depth → /skeleton (15 NiTE joints) and /floor, with nothing proprietary.

For depth cameras without NiTE2. Each /depth frame goes through
:class:`nodes.tracker.skeleton_tracker.SkeletonTracker` (floor RANSAC, nearest person blob,
articulated capsule fit, limb re-detection, loss detection; initialisation is automatic — no
calibration pose). While a user is tracked the node publishes /skeleton (camera frame, metres,
confidence 1 = supported by depth points, 0.5 = predicted/occluded); /floor (latched) whenever the
fitted floor plane changes. Malformed frames (wrong dtype or shape, implausible intrinsics, all
zeros) are counted in /diagnostics and dropped; a change of intrinsics or size restarts the
tracker. /diagnostics → ``tracker``: state, counts, compute time (median, p95).
"""

from __future__ import annotations

import math
import os
import time
from collections import Counter

import numpy as np

import messages as msg
from messages.joint_sets import NITE15
from nodes.runtime import Node, Parameter


def check_depth(m: msg.DepthImage) -> tuple[str, str] | None:
    """(kind, explanation) of why a /depth frame cannot be tracked, or None."""
    d = m.depth
    if not isinstance(d, np.ndarray) or d.ndim != 2 or d.dtype != np.uint16:
        return "format", f"depth must be a 2-D uint16 image (got {getattr(d, 'dtype', type(d))} {getattr(d, 'shape', '')})"
    h, w = d.shape
    if not (60 <= h <= 2048 and 80 <= w <= 2048):
        return "size", f"depth size {w}x{h} outside 80x60..2048x2048"
    k = (m.fx, m.fy, m.cx, m.cy)
    if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in k):
        return "intrinsics", f"intrinsics not finite: fx={m.fx} fy={m.fy} cx={m.cx} cy={m.cy}"
    if not (0.3 * w <= m.fx <= 5 * w and 0.3 * w <= m.fy <= 5 * w):
        return "intrinsics", f"focal length fx={m.fx:.1f} fy={m.fy:.1f} implausible for a {w}-pixel-wide image"
    if not (0 <= m.cx <= w and 0 <= m.cy <= h):
        return "intrinsics", f"principal point ({m.cx:.1f}, {m.cy:.1f}) outside the {w}x{h} image"
    if not d.any():
        return "empty", "all pixels zero (no depth)"
    return None


class TrackerNode(Node):
    """Depth-only skeleton tracker: /depth → /skeleton, /floor."""

    parameters = [
        Parameter("stride", int, 2, range=(1, 8), description="pixel step at 320x240 (scaled for other sizes)"),
        Parameter("max_points", int, 1200, range=(100, 20000), description="body points used by the fit"),
        Parameter("iterations", int, 8, range=(1, 50), description="Gauss-Newton iterations per frame"),
        Parameter("max_range", float, 6.0, range=(0.5, 20.0), description="ignore depth beyond (m)"),
        Parameter("floor", bool, True, description="publish /floor (the fitted floor plane)"),
        Parameter("user_id", int, 1, range=(0, 1 << 30), description="user_id of the published skeleton"),
        Parameter("seed", int, 0, description="RANSAC random seed"),
        Parameter("mode", str, "auto", choices=("auto", "always"),
                  description="auto: stand by while another node (NiTE2 in the sensor) publishes /skeleton; "
                              "always: track regardless"),
    ]

    def setup(self) -> None:
        from threadpoolctl import threadpool_limits
        threadpool_limits(1)        # 45×45 solves: BLAS threads only contend on a shared machine

        from nodes.tracker.articulated_fit import FitConfig
        from nodes.tracker.skeleton_tracker import SkeletonTracker, TrackerConfig
        p = self.params
        cfg = TrackerConfig(stride=p.stride, max_points=p.max_points, max_range=p.max_range,
                            fit=FitConfig(iterations=p.iterations))
        self.tracker = SkeletonTracker(cfg, seed=p.seed)
        self._warm_up()
        self.skeleton_pub = self.publisher("/skeleton", msg.Skeleton)
        self.floor_pub = self.publisher("/floor", msg.FloorPlane, latched=True) if p.floor else None
        self.subscribe("/depth", msg.DepthImage, self.on_depth, queue=2)
        self.counts: Counter[str] = Counter()
        self.dropped: Counter[str] = Counter()
        self._compute = np.zeros(300)
        self._n = 0
        self._last_warning = 0.0
        self._last_state = None
        self.diagnostics_extra["tracker"] = {"state": "no_depth", "initialisation": "automatic (no calibration pose)"}
        self.standing_by: str | None = None
        if p.mode == "auto":
            self._check_other_trackers()
            self.timer(1.0, self._check_other_trackers)
        self.log.info("depth-only tracker: waiting for /depth (automatic initialisation, no calibration pose)")

    def _warm_up(self) -> None:
        """Compile the numba kernels now (cached on disk), not on the first frame."""
        from nodes.tracker.skeleton_tracker import SkeletonTracker
        depth = np.zeros((240, 320), np.uint16)
        depth[60:200, 140:180] = 2500
        depth[200:, :] = 2000
        SkeletonTracker().step(depth, 286.0, 286.0, 160.0, 120.0)

    def _check_other_trackers(self) -> None:
        from nodes.runtime.discovery import Directory
        topic = self.resolve_topic("/skeleton")
        others = [r.name for r in Directory().records() if topic in r.publishes
                  and not (r.pid == os.getpid() and r.name == self.name)]
        other = others[0] if others else None
        if other != self.standing_by:
            if other:
                self.log.info("%s publishes %s (NiTE2): the depth tracker stands by", other, topic)
            elif self.standing_by:
                self.log.info("%s stopped publishing %s: the depth tracker takes over", self.standing_by, topic)
                self.tracker.reset()
            self.standing_by = other
            self.diagnostics_extra.setdefault("tracker", {})["standing_by_for"] = other

    def on_depth(self, m: msg.DepthImage) -> None:
        if self.standing_by:
            self.counts["standby_frames"] += 1
            return
        bad = check_depth(m)
        if bad is not None:
            self._drop(*bad)
            return
        t0 = time.perf_counter()
        out = self.tracker.step(m.depth, float(m.fx), float(m.fy), float(m.cx), float(m.cy))
        self.counts["frames"] += 1
        self.counts[out.state] += 1
        if out.redetected:
            self.counts["limb_redetections"] += 1
        if out.floor is not None and out.floor_changed and self.floor_pub is not None:
            self.floor_pub.publish(msg.FloorPlane(
                normal=out.floor.normal.astype(np.float32), offset=float(out.floor.offset),
                confidence=float(np.clip(1.0 - out.floor.rms / 0.02, 0.1, 1.0)), source="depth",
                frame_id=m.frame_id, stamp=m.stamp))
            self.counts["floor_updates"] += 1
        if out.joints is not None:
            self.skeleton_pub.publish(msg.Skeleton(joint_set=NITE15, user_id=self.params.user_id,
                                                   positions=out.joints, confidence=out.confidence,
                                                   stamp=m.stamp))
            self.counts["published"] += 1
        if out.state != self._last_state:
            self.log.info("tracker: %s", {"tracking": "user found, tracking",
                                           "searching": "a blob but no body fit yet (searching)",
                                           "no_person": "no user in view"}[out.state])
            self._last_state = out.state
        self._compute[self._n % len(self._compute)] = time.perf_counter() - t0
        self._n += 1
        self._update_diagnostics(out)

    def _update_diagnostics(self, out=None) -> None:
        n = min(self._n, len(self._compute))
        c = self._compute[:max(n, 1)] * 1e3
        d = {"state": out.state if out is not None else self.diagnostics_extra["tracker"].get("state"),
             "users": 1 if out is not None and out.state == "tracking" else 0,
             "initialisation": "automatic (no calibration pose)",
             "standing_by_for": self.standing_by, **self.counts, "dropped": dict(self.dropped),
             "compute_ms": {"median": float(np.median(c)), "p95": float(np.percentile(c, 95))}}
        if out is not None:
            d["explained"] = round(out.explained, 3)
        self.diagnostics_extra["tracker"] = d

    def _drop(self, kind: str, reason: str) -> None:
        self.dropped[kind] += 1
        self.counts["bad_frames"] += 1
        self._update_diagnostics()
        now = time.monotonic()
        if now - self._last_warning > 1.0:
            self.log.warning("dropped a /depth frame: %s (%d dropped so far)", reason, sum(self.dropped.values()))
            self._last_warning = now

"""depth_sim: a simulated Kinect v1 in place of a camera — a body performs a clip, /depth comes out.

Publishes, at ``rate`` Hz with stamps of "now" (like a live sensor):

* ``/depth`` (``DepthImage``, uint16 mm, the :class:`~nodes.depth_sim.camera.KinectV1` model);
* ``/depth/labels`` (``LabelImage``: body part per pixel, legend :data:`~.body_parts.LEGEND`);
* ``/skeleton/truth`` (``Skeleton``, the body's own 15 NiTE joints, camera frame, confidence 1);
* ``/floor`` (``FloorPlane``, latched: the true floor in the camera frame, source ``sim``).

The clip plays in real time: frame ``i`` is the one due ``i/rate`` s after the start, so a slow
frame makes the next ones skip (counted as ``skipped`` in /diagnostics) instead of slowing the
clip. With ``loop`` the clip starts again (new sensor noise each pass); without, the node exits
(status 0) after the last frame. /diagnostics carries ``frame_ms`` (skinning, render incl. the
sensor model, publish; median and p95 of the last 300 frames).
"""

from __future__ import annotations

import time

import numpy as np

import messages as msg
from nodes.runtime import Node, Parameter, UserError

from .body import WEIGHTS
from .camera import RESOLUTIONS


class DepthSimNode(Node):
    """Renders a body performing a clip through a Kinect v1 model: /depth, /depth/labels, /skeleton/truth, /floor."""

    parameters = [
        Parameter("body", str, "rigs/makehuman/rig.yaml", description="rig file of the body to render (rigs/*/rig.yaml)"),
        Parameter("clip", str, description="BVH file, or MCAP bag with /pose (of the body's rig) or /skeleton"),
        Parameter("resolution", str, "320x240", choices=tuple(RESOLUTIONS), description="depth image size"),
        Parameter("rate", float, 30.0, range=(0.5, 120.0), description="frames per second"),
        Parameter("seed", int, 0, description="sensor-noise seed (same seed, same frames)"),
        Parameter("loop", bool, True, description="start the clip again at its end (else exit)"),
        Parameter("camera_height", float, 1.0, range=(0.05, 5.0), description="camera above the floor (m)"),
        Parameter("camera_pitch", float, 3.0, range=(-60.0, 60.0), description="camera tilt down (degrees, + = down)"),
        Parameter("distance", float, 2.8, range=(0.5, 10.0), description="performer's mean distance from the camera (m)"),
        Parameter("play_area", float, 0.5, range=(0.0, 20.0),
                  description="keep the clip's slow travel within this many m of that spot (0 = as captured)"),
        Parameter("wall_gap", float, 1.5, range=(0.0, 20.0), description="back wall this far behind the performer (m); 0 = no wall"),
        Parameter("sensor_model", str, "kinect", choices=("kinect", "ideal"),
                  description="kinect: noise, quantisation, dropouts, shadow; ideal: quantisation only"),
        Parameter("weights", str, "auto", choices=WEIGHTS, description="skin weights: the rig's artist weights if any, else heat"),
    ]

    def setup(self) -> None:
        from threadpoolctl import threadpool_limits
        threadpool_limits(1)        # small products; BLAS threads only spin on a shared machine

        from .camera import KinectV1
        from .render import Artifacts
        from .simulate import Simulator
        p = self.params
        try:
            camera = KinectV1.create(p.resolution, height=p.camera_height, pitch_deg=p.camera_pitch)
            self.sim = Simulator(p.clip, p.body, camera, seed=p.seed, rate=p.rate, distance=p.distance,
                                 play_area=p.play_area or None,
                                 wall_gap=p.wall_gap if p.wall_gap > 0 else None,
                                 artifacts=Artifacts() if p.sensor_model == "kinect" else Artifacts.none())
        except UserError as e:
            raise UserError(f"node '{self.name}': {e}") from None
        if len(self.sim) == 0:
            raise UserError(f"node '{self.name}': parameter 'clip': {p.clip} has no frames")
        self.camera = camera
        self.sim.frame(0)           # compiles the numba kernels (cached on disk) before the clock starts
        self.depth_pub = self.publisher("/depth", msg.DepthImage)
        self.labels_pub = self.publisher("/depth/labels", msg.LabelImage)
        self.truth_pub = self.publisher("/skeleton/truth", msg.Skeleton)
        self.floor_pub = self.publisher("/floor", msg.FloorPlane, latched=True)
        n, d = self.sim.floor_plane()
        self.floor_pub.publish(msg.FloorPlane(normal=n.astype(np.float32), offset=d, confidence=1.0,
                                              source="sim", stamp=time.time()))
        from .body_parts import LEGEND
        self.legend = list(LEGEND)
        self.ones = np.ones(15, dtype=np.float32)
        self.start = time.monotonic()
        self.start_stamp = time.time()
        self.ticks = 0              # frames due so far (over every loop)
        self.published = 0
        self.skipped = 0
        self.costs: list[tuple[float, float, float]] = []
        self.diagnostics_extra.update(body=self.sim.body.name, clip=str(p.clip), frames=len(self.sim),
                                      resolution=camera.resolution, skipped=0)
        self.timer(1.0 / p.rate, self._tick)
        self.timer(1.0, self._report)
        self.log.info("ready: %s performs %s (%d frames, %.1f s) at %s, %.0f Hz, camera %.2f m high, pitch %.1f°, "
                      "performer at %.1f m", self.sim.body.name, p.clip, len(self.sim), len(self.sim) / p.rate,
                      camera.resolution, p.rate, p.camera_height, p.camera_pitch, p.distance)

    def _tick(self) -> None:
        p = self.params
        due = int((time.monotonic() - self.start) * p.rate)
        if due < self.ticks:
            return
        if due > self.ticks:
            self.skipped += due - self.ticks
            self.diagnostics_extra["skipped"] = self.skipped
        tick = due
        self.ticks = due + 1
        n = len(self.sim)
        loop, i = divmod(tick, n)
        if loop and not p.loop:
            self.log.info("end of clip after %d frames", self.published)
            self.shutdown(0)
            return
        frame = self.sim.frame(i, seed_offset=loop)
        t0 = time.perf_counter()
        stamp = self.start_stamp + tick / p.rate
        c = self.camera
        self.depth_pub.publish(msg.DepthImage(depth=frame.depth, fx=c.fx, fy=c.fy, cx=c.cx, cy=c.cy, stamp=stamp))
        self.labels_pub.publish(msg.LabelImage(labels=frame.labels, legend=self.legend, stamp=stamp))
        self.truth_pub.publish(msg.Skeleton(positions=frame.truth.astype(np.float32), confidence=self.ones, stamp=stamp))
        self.published += 1
        self.costs.append((frame.timings_ms["skin"], frame.timings_ms["render"], (time.perf_counter() - t0) * 1e3))

    def _report(self) -> None:
        if not self.costs:
            return
        a = np.asarray(self.costs[-300:])
        del self.costs[:-300]
        self.diagnostics_extra["frame_ms"] = {
            name: {"median": round(float(np.median(a[:, k])), 2), "p95": round(float(np.percentile(a[:, k], 95)), 2)}
            for k, name in enumerate(("skin", "render", "publish"))}

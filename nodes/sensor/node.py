"""The ``sensor_openni2`` node: live depth (and colour, and NiTE2 skeletons) from OpenNI2.

Opens a device by URI — any connected device, a specific one, OpenNI2's Dummy device or an
``.oni`` recording (see :mod:`nodes.sensor.device`) — and publishes ``/depth`` (uint16 mm with
pinhole intrinsics from the device's field of view), ``/color`` when ``color`` is set, and
``/skeleton`` from NiTE2 when it is installed (:mod:`nodes.sensor.nite`; without it the node says
so once and publishes depth only — the tracker node then makes skeletons). All OpenNI2 calls run
on the process's OpenNI2 thread (:mod:`nodes.sensor.reader`), which hands frames to the node's
loop; a live device that goes silent is reopened every ``reconnect`` seconds; a recording ends
the node (status 0) unless ``loop``. Stamps: live frames keep the device clock's spacing, slowly
tied to Unix time; recorded frames keep the recorded timing.
"""

from __future__ import annotations

import math
import time

import messages as msg
from nodes.sensor import nite
from nodes.sensor.device import Frame, Sensor, StampClock, check_recording, parse_mode, parse_uri
from nodes.sensor.reader import SensorReader
from nodes.runtime import Node, Parameter, UserError
from nodes.paths import resolve


class SensorOpenNI2Node(Node):
    """Depth camera input through OpenNI2: /depth, /color (optional), /skeleton (with NiTE2)."""

    parameters = [
        Parameter("uri", str, "", description="'' = any device, 'dummy', a device URI (oni devices), or an .oni file"),
        Parameter("color", bool, False, description="also publish /color"),
        Parameter("mode", str, "", description="depth mode WIDTHxHEIGHT[@FPS]; '' = the device's default"),
        Parameter("skeleton", str, "auto", choices=("auto", "nite", "off"),
                  description="/skeleton from NiTE2: auto = when installed, nite = required, off = never"),
        Parameter("fov", list, [], description="[horizontal, vertical] field of view in degrees, for devices "
                                               "that report none (default: PS1080 nominal 58.1, 45.3)"),
        Parameter("rate", float, 1.0, range=(0.0, 100.0),
                  description="recordings: speed factor; 0 = as fast as read, without skipping frames"),
        Parameter("loop", bool, False, description="recordings: play again from the start at the end"),
        Parameter("exit_at_end", bool, True, description="recordings: exit when done"),
        Parameter("wait_for", list, [], description="recordings: start playing once these of the node's topics "
                                                    "have a subscriber (e.g. [/depth])"),
        Parameter("wait_timeout", float, 10.0, range=(0.0, 3600.0), description="recordings: play anyway after (s)"),
        Parameter("reconnect", float, 1.0, range=(0.05, 60.0), description="live devices: seconds between reopen attempts"),
        Parameter("frame_id", str, "camera", description="frame_id of the images"),
    ]

    def setup(self) -> None:
        p = self.params
        target = parse_uri(p.uri)
        if target.kind == "file":
            target = parse_uri(str(resolve(p.uri, "recording")))
            check_recording(target.label)
        fov = None
        if p.fov:
            if len(p.fov) != 2 or not all(isinstance(v, (int, float)) and 0 < v < 180 for v in p.fov):
                raise UserError(f"parameter 'fov': expected [horizontal, vertical] degrees in (0, 180), got {p.fov}")
            fov = (math.radians(p.fov[0]), math.radians(p.fov[1]))
        sensor = Sensor(target, color=p.color, mode=parse_mode(p.mode), rate=p.rate, loop=p.loop, fov=fov, log=self.log)
        source = sensor
        self.skeleton_pub = None
        if p.skeleton != "off":
            install, why = nite.find_install()
            if install is None:
                if p.skeleton == "nite":
                    raise UserError(f"parameter 'skeleton': nite: {why}")
                self.log.info("%s: publishing /depth only; /skeleton comes from the depth-only tracker node "
                              "(launch/live.yaml starts it: tracker:=auto)", why)
            else:
                source = nite.NiteSource(sensor, nite.nite2_module(), install, self.log)
                self.skeleton_pub = self.publisher("/skeleton", msg.Skeleton)
        self.depth_pub = self.publisher("/depth", msg.DepthImage)
        self.color_pub = self.publisher("/color", msg.ColorImage) if p.color else None
        self.clock = StampClock(track_drift=not sensor.is_file)
        self.counts = {"depth": 0, "color": 0, "skeleton": 0}
        self.sensor = sensor
        self.reader = SensorReader(
            source, target.label,
            on_items=lambda items: self.call_soon_threadsafe(self.on_items, items),
            on_end=lambda: self.call_soon_threadsafe(self.on_end),
            on_fatal=lambda err: self.call_soon_threadsafe(self.on_fatal, err),
            on_reopen=lambda: self.call_soon_threadsafe(self.clock.reset),
            log=self.log, retry=p.reconnect)
        waiting = [self.resolve_topic(t) for t in p.wait_for] if sensor.is_file else []
        unknown = [t for t in waiting if t not in self.publishers or t == "/diagnostics"]
        if unknown:
            raise UserError(f"parameter 'wait_for': {unknown[0]} is not a topic of this node "
                            f"(it publishes {', '.join(t for t in self.publishers if t != '/diagnostics')})")
        if waiting:
            self._wait_deadline = time.monotonic() + p.wait_timeout
            self._wait_timer = self.timer(0.01, lambda: self._start_when_subscribed(waiting))
        else:
            self._start_reader()

    def _start_when_subscribed(self, topics: list[str]) -> None:
        ready = all(self.publishers[t].subscriber_count > 0 for t in topics)
        if ready or time.monotonic() > self._wait_deadline:
            self._wait_timer.cancel()
            if not ready:
                self.log.warning("no subscriber on %s after %.1f s; playing anyway", ", ".join(topics),
                                 self.params.wait_timeout)
            self._start_reader()

    def _start_reader(self) -> None:
        sensor = self.sensor
        self.reader.start()
        self.diagnostics_extra.update(uri=self.reader.label, fov_assumed=bool(sensor.fov_assumed),
                                      skeleton="nite2" if self.skeleton_pub else "none")
        k = sensor.intrinsics["depth"]
        self.log.info("%s: depth %s fx=%.1f fy=%.1f cx=%.1f cy=%.1f", self.reader.label,
                      "from a recording" if sensor.is_file else "live", k.fx, k.fy, k.cx, k.cy)

    def on_items(self, items: list) -> None:
        fid = self.params.frame_id
        for item in items:
            stamp = self.clock.stamp(item.timestamp_us)
            if isinstance(item, Frame):
                k = item.intrinsics
                if item.sensor == "depth":
                    self.depth_pub.publish(msg.DepthImage(depth=item.image, fx=k.fx, fy=k.fy, cx=k.cx, cy=k.cy,
                                                          frame_id=fid, stamp=stamp))
                elif self.color_pub is not None:
                    self.color_pub.publish(msg.ColorImage(rgb=item.image, fx=k.fx, fy=k.fy, cx=k.cx, cy=k.cy,
                                                          frame_id=fid, stamp=stamp))
                self.counts[item.sensor] += 1
            elif self.skeleton_pub is not None:
                self.skeleton_pub.publish(msg.Skeleton(joint_set="nite15", user_id=item.user_id,
                                                       positions=item.positions, confidence=item.confidence,
                                                       stamp=stamp))
                self.counts["skeleton"] += 1
        self.diagnostics_extra.update(frames=dict(self.counts), reconnects=self.reader.reconnects)

    def on_end(self) -> None:
        self.log.info("%s: end of recording after %d depth frames", self.reader.label, self.counts["depth"])
        if self.params.exit_at_end:
            self.shutdown(0)

    def on_fatal(self, err: UserError) -> None:
        raise err  # the loop logs it as one line and exits with status 2

    def teardown(self) -> None:
        reader = getattr(self, "reader", None)
        if reader is not None and reader.started and not reader.stop(timeout=3.0):
            self.log.warning("%s: OpenNI2 did not return within 3 s; leaving its thread behind", reader.label)

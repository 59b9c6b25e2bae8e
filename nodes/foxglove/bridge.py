"""The graph's messages onto Foxglove channels: one mapping for the live server and the MCAP export.

:class:`SceneBridge` keeps what the mapping needs from earlier messages (the latched rig and mesh
topology, the last pose, where the camera frame stands) and logs each incoming message, converted by
:mod:`nodes.foxglove.conversion`, on Foxglove channels of one ``foxglove.Context``. Whatever sinks
that context has receive them: the WebSocket server of the ``foxglove`` node, or the MCAP writer of
``bag export --foxglove``. Channels are created when their first message comes, so Foxglove lists
what the graph (or the bag) has. A message is only converted when some sink wants its channel.
"""

from __future__ import annotations

import logging
import time

import foxglove
import numpy as np

import messages as msg
from nodes.viewer.scene import SIDE_OFFSET

from . import conversion as cv

log = logging.getLogger(__name__)

class SceneBridge:
    """Converts graph messages and logs them on ``context``'s channels (see the module doc)."""

    def __init__(self, context: foxglove.Context, *, skeleton_topics=("/skeleton", "/skeleton/filtered"),
                 side_offset: float = SIDE_OFFSET, camera_position=None, max_rate: float = 0.0,
                 points_stride: int = 2) -> None:
        self.context = context
        self.skeleton_topics = tuple(skeleton_topics)
        self.side_offset = side_offset
        self.fixed_camera = tuple(camera_position) if camera_position else None
        self.camera_position = self.fixed_camera
        self.first_skeleton: msg.Skeleton | None = None
        self.floor_y: float | None = None
        self._floor_from_mesh = False
        self.anchor = (0.0, 0.0)
        self.min_interval = 1.0 / max_rate if max_rate > 0 else 0.0
        self.points_stride = points_stride
        self.channels: dict[str, foxglove.Channel] = {}
        self.rig: msg.Rig | None = None
        self.pose: msg.Pose | None = None
        self.mesh: cv.MeshSceneEncoder | None = None
        self.counts: dict[str, int] = {}
        self.dropped: dict[str, int] = {}
        self._last_heavy: dict[str, float] = {}

    # ----------------------------------------------------------------- channels
    def channel(self, topic: str, schema_type: str | None) -> foxglove.Channel:
        ch = self.channels.get(topic)
        if ch is None:
            if schema_type is None:
                ch = foxglove.Channel(topic, schema=cv.DIAGNOSTICS_JSON_SCHEMA, context=self.context)
            else:
                ch = foxglove.Channel(topic, schema=cv.schema(schema_type), message_encoding="protobuf",
                                      context=self.context)
            self.channels[topic] = ch
        return ch

    def _wanted(self, topic: str, schema_type: str | None) -> foxglove.Channel | None:
        ch = self.channel(topic, schema_type)
        return ch if ch.has_sinks() else None

    def _log(self, ch: foxglove.Channel, data, log_time: int | None) -> None:
        ch.log(data, log_time=log_time)
        topic = ch.topic()
        self.counts[topic] = self.counts.get(topic, 0) + 1

    def _drop(self, topic: str, why: str) -> None:
        n = self.dropped[topic] = self.dropped.get(topic, 0) + 1
        if n == 1 or n % 1000 == 0:
            log.warning("%s: dropped %d message(s): %s", topic, n, why)

    def _rate_limited(self, topic: str, now: float) -> bool:
        if not self.min_interval:
            return False
        if now - self._last_heavy.get(topic, -1e18) < self.min_interval:
            return True
        self._last_heavy[topic] = now
        return False

    # ----------------------------------------------------------------- messages
    def handle(self, topic: str, m: msg.Message, log_time: int | None = None) -> None:
        """Convert and log one graph message that arrived on ``topic`` (``log_time`` in ns since the
        epoch; None = now). Messages this mapping has no use for are ignored."""
        if isinstance(m, msg.Skeleton):
            self.on_skeleton(topic, m, log_time)
        elif isinstance(m, msg.Rig):
            self.on_rig(m)
        elif isinstance(m, msg.Pose):
            if topic == "/pose":
                self.on_pose(m, log_time)
        elif isinstance(m, msg.MeshTopology):
            self.on_topology(m)
        elif isinstance(m, msg.MeshVertices):
            if topic == "/mesh":
                self.on_mesh(m, log_time)
        elif isinstance(m, msg.DepthImage):
            self.on_depth(m, log_time)
        elif isinstance(m, msg.ColorImage):
            self.on_color(m, log_time)
        elif isinstance(m, msg.Diagnostics):
            self.on_diagnostics(m, log_time)

    def on_skeleton(self, topic: str, m: msg.Skeleton, log_time: int | None = None) -> None:
        if topic not in self.skeleton_topics:
            return
        if self.first_skeleton is None and np.isfinite(m.positions).any():
            self.first_skeleton = m
            self._place_camera()
            self.publish_frames(m.stamp, log_time)
        ch = self._wanted(topic, "SceneUpdate")
        if ch is not None:
            self._log(ch, cv.skeleton_scene(m, topic), log_time)

    def on_rig(self, m: msg.Rig) -> None:
        self.rig = m
        root = int(np.flatnonzero(np.asarray(m.parents) < 0)[0]) if len(m.parents) else None
        if root is not None:
            self.anchor = (float(m.rest_positions[root][0]), float(m.rest_positions[root][2]))
        self._place_camera()

    def _place_camera(self) -> None:
        """Auto placement of the camera frame (see conversion.camera_beside), redone when the rig or
        the mesh (the floor) become known after the first skeleton."""
        if self.fixed_camera is None and self.first_skeleton is not None:
            self.camera_position = cv.camera_beside(self.first_skeleton, self.side_offset, self._floor(), self.anchor)

    def _floor(self) -> float:
        if self.floor_y is not None:
            return self.floor_y
        if self.rig is not None and len(self.rig.rest_positions):
            return float(np.min(np.asarray(self.rig.rest_positions)[:, 1]))   # the ankles: nearly the floor
        return 0.0

    def on_pose(self, m: msg.Pose, log_time: int | None = None) -> None:
        self.pose = m
        rig = self.rig
        if rig is None:
            self._drop("/rig", "no /rig received yet")
            return
        if len(rig.parents) != len(m.rotations):
            self._drop("/rig", f"pose has {len(m.rotations)} joints, rig {rig.name!r} {len(rig.parents)}")
            return
        ch = self._wanted("/rig", "SceneUpdate")
        if ch is not None:
            self._log(ch, cv.rig_scene(rig, m, self.side_offset), log_time)
        self.publish_frames(m.stamp, log_time)

    def publish_frames(self, stamp: float | None = None, log_time: int | None = None) -> None:
        """FrameTransforms of world, character, camera and (with a rig and a pose) the joints."""
        ch = self._wanted("/tf", "FrameTransforms")
        if ch is None:
            return
        rig, pose = self.rig, self.pose
        if rig is not None and pose is not None and len(rig.parents) != len(pose.rotations):
            pose = None
        stamp = time.time() if stamp is None else stamp
        self._log(ch, cv.frame_transforms(stamp, self.camera_position, rig, pose, self._floor()), log_time)

    def on_topology(self, m: msg.MeshTopology) -> None:
        try:
            self.mesh = cv.MeshSceneEncoder(m)
        except ValueError as e:
            self.mesh = None
            self._drop("/mesh", f"bad /mesh/topology: {e}")
            return
        if len(m.rest_vertices) and not self._floor_from_mesh:
            self.floor_y = float(np.min(np.asarray(m.rest_vertices)[:, 1]))
            self._place_camera()

    def on_mesh(self, m: msg.MeshVertices, log_time: int | None = None) -> None:
        if self.mesh is None:
            self._drop("/mesh", "no /mesh/topology received yet")
            return
        self._floor_from_first_mesh(m, log_time)
        ch = self._wanted("/mesh", "SceneUpdate")
        if ch is None or self._rate_limited("/mesh", time.monotonic() if log_time is None else log_time * 1e-9):
            return
        try:
            data = self.mesh.encode(m.vertices, m.stamp)
        except ValueError as e:
            self._drop("/mesh", str(e))
            return
        self._log(ch, data, log_time)

    def _floor_from_first_mesh(self, m: msg.MeshVertices, log_time: int | None) -> None:
        """The floor is where the character's feet are in its first frame (the retarget plants them
        on its own floor estimate, which need not be the rest pose's lowest vertex)."""
        if self._floor_from_mesh or self.mesh is None or len(m.vertices) != self.mesh.vertex_count:
            return
        self._floor_from_mesh = True
        self.floor_y = float(np.min(np.asarray(m.vertices)[:, 1]))
        self._place_camera()
        self.publish_frames(m.stamp, log_time)

    def on_depth(self, m: msg.DepthImage, log_time: int | None = None) -> None:
        ch = self._wanted("/depth", "RawImage")
        if ch is not None and not self._rate_limited("/depth", time.monotonic() if log_time is None else log_time * 1e-9):
            self._log(ch, cv.depth_image(m), log_time)
        cal = self._wanted("/depth/calibration", "CameraCalibration")
        if cal is not None:
            self._log(cal, cv.camera_calibration(m), log_time)
        points = self._wanted("/depth/points", "PointCloud") if self.points_stride else None
        if points is not None and not self._rate_limited("/depth/points",
                                                         time.monotonic() if log_time is None else log_time * 1e-9):
            self._log(points, cv.depth_points(m, self.points_stride), log_time)

    def on_color(self, m: msg.ColorImage, log_time: int | None = None) -> None:
        ch = self._wanted("/color", "RawImage")
        if ch is not None and not self._rate_limited("/color", time.monotonic() if log_time is None else log_time * 1e-9):
            self._log(ch, cv.color_image(m), log_time)

    def on_diagnostics(self, m: msg.Diagnostics, log_time: int | None = None) -> None:
        ch = self._wanted("/diagnostics", None)
        if ch is not None:
            self._log(ch, cv.diagnostics_json(m), log_time)

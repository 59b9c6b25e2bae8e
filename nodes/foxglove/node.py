"""The ``foxglove`` node: watch the running graph in Foxglove (or Lichtblick), live, with its stock panels.

A Foxglove WebSocket server (the ``foxglove-sdk`` package's, protocol ``foxglove.websocket.v1``)
publishing the graph's topics converted to Foxglove's own schemas (see
:mod:`nodes.foxglove.conversion`): the sensor skeleton, the rig and the skinned character in 3D
(``SceneUpdate``), the rig's joints as ``FrameTransforms``, the depth image (``RawImage``) with its
``CameraCalibration`` and as a ``PointCloud`` in the camera frame, and every node's ``/diagnostics`` as JSON for the Plot panel. Open
``launch/foxglove_layout.json`` in Foxglove for a ready layout.

    depthpuppet run foxglove                         # beside a running graph; ws://127.0.0.1:8765
    depthpuppet launch launch/demo.yaml             # with  include: [launch/foxglove.yaml]

It listens on loopback only unless ``host`` says otherwise (``host:=0.0.0.0`` lets anyone who can
reach the machine watch the graph; there is no authentication).

Bandwidth stays bounded and a slow client never stalls the graph: every subscription is
``queue="latest"`` (the node sees only the newest frame of each topic; frames it could not take in
time are skipped upstream, not queued), a message is converted only when a client subscribed to its
channel, and the SDK keeps at most ``backlog`` outgoing messages per client, dropping the oldest
data message when a client does not read (``tests/foxglove/test_slow_client.py`` stops a client's
reads for 10 s and checks all of this). ``max_rate`` thins the heavy channels (/mesh ≈ 0.7 MB a frame, /depth 0.6 MB) further
for a remote viewer on a slow link.
"""

from __future__ import annotations

import ipaddress
import time

import foxglove

import messages as msg
from nodes.errors import UserError
from nodes.runtime import Node, Parameter
from nodes.viewer.scene import SIDE_OFFSET

from .bridge import SceneBridge

LOOPBACK_HOSTS = ("localhost",)


def is_loopback(host: str) -> bool:
    if host in LOOPBACK_HOSTS:
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


class FoxgloveNode(Node):
    """A Foxglove WebSocket server showing the graph (skeleton, rig, character, depth, diagnostics)."""

    parameters = [
        Parameter("host", str, "127.0.0.1",
                  description="address to listen on; loopback = this machine only (0.0.0.0: the network, on purpose)"),
        Parameter("port", int, 8765, range=(0, 65535), description="TCP port (0: any free port; logged)"),
        Parameter("backlog", int, 16, range=(1, 4096),
                  description="outgoing messages buffered per client; a client that does not read loses the oldest"),
        Parameter("max_rate", float, 0.0, range=(0.0, 1000.0),
                  description="at most this many /mesh, /depth and /color messages a second per channel (0: all)"),
        Parameter("skeletons", list, ["/skeleton", "/skeleton/filtered"], description="Skeleton topics to draw"),
        Parameter("mesh", bool, True, description="the character (/mesh/topology + /mesh)"),
        Parameter("rig", bool, True, description="the rig (/rig + /pose): lines and spheres, and /tf joint frames"),
        Parameter("depth", bool, True, description="the depth image (/depth) and the colour image (/color)"),
        Parameter("points_stride", int, 2, range=(0, 64),
                  description="/depth/points: back-project every n-th pixel of /depth to a point cloud (0: none)"),
        Parameter("diagnostics", bool, True, description="every node's /diagnostics as JSON (Plot panel)"),
        Parameter("side_offset", float, SIDE_OFFSET, range=(-10.0, 10.0),
                  description="how far beside the character the skeleton and the rig stand (m)"),
        Parameter("camera_position", list, [],
                  description="camera frame origin in the character frame [x, y, z] (m); empty: from the first skeleton"),
    ]

    def setup(self) -> None:
        p = self.params
        if p.camera_position and (len(p.camera_position) != 3
                                  or not all(isinstance(v, (int, float)) for v in p.camera_position)):
            raise UserError(f"node '{self.name}': parameter 'camera_position': expected [x, y, z] in metres, "
                            f"got {p.camera_position!r}")
        self.context = foxglove.Context()
        try:
            self.server = foxglove.start_server(name=f"depthpuppet {self.name}", host=p.host, port=p.port,
                                                context=self.context, message_backlog_size=p.backlog)
        except Exception as e:  # the SDK raises RuntimeError for a port in use or a bad address
            raise UserError(f"node '{self.name}': cannot listen on {p.host}:{p.port}: {e}") from None
        self.bridge = SceneBridge(self.context, skeleton_topics=p.skeletons, side_offset=p.side_offset,
                                  camera_position=p.camera_position or None, max_rate=p.max_rate,
                                  points_stride=p.points_stride)
        for topic in p.skeletons:
            self.subscribe(topic, msg.Skeleton, lambda m, t=topic: self.bridge.on_skeleton(t, m), queue="latest")
        if p.rig:
            self.subscribe("/rig", msg.Rig, self.bridge.on_rig, queue="latest")
            self.subscribe("/pose", msg.Pose, self.bridge.on_pose, queue="latest")
        if p.mesh:
            self.subscribe("/mesh/topology", msg.MeshTopology, self.bridge.on_topology, queue="latest")
            self.subscribe("/mesh", msg.MeshVertices, self.bridge.on_mesh, queue="latest")
        if p.depth:
            self.subscribe("/depth", msg.DepthImage, self.bridge.on_depth, queue="latest")
            self.subscribe("/color", msg.ColorImage, self.bridge.on_color, queue="latest")
        if p.diagnostics:
            # every node reports once a second: a queue (not "latest") so that no node's report is lost
            self.subscribe("/diagnostics", msg.Diagnostics, self.bridge.on_diagnostics, queue=100)
        # frames for a client that connects while nothing moves (transforms are not latched in Foxglove)
        self.timer(1.0, lambda: self.bridge.publish_frames(time.time()))
        self.timer(1.0, self._update_diagnostics)
        url = f"ws://{p.host}:{self.server.port}"
        self.log.info("Foxglove WebSocket server on %s (Foxglove: Open connection > Foxglove WebSocket)", url)
        if not is_loopback(p.host):
            self.log.warning("listening on %s: anyone who can reach this machine can watch the graph "
                             "(no authentication)", p.host)
        self.diagnostics_extra.update(url=url)

    def _update_diagnostics(self) -> None:
        self.diagnostics_extra.update(sent=dict(self.bridge.counts), dropped=dict(self.bridge.dropped))

    def teardown(self) -> None:
        server = getattr(self, "server", None)
        if server is not None:
            server.stop()

"""SceneBridge into an MCAP sink of the SDK (no sockets): what it logs, and what it drops and counts."""

from __future__ import annotations

import io

import foxglove
import numpy as np
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from mcap.reader import make_reader

import messages as msg
from nodes.foxglove.bridge import SceneBridge

from .test_conversion import STAMP, quarter_turn_pose, standing_skeleton, three_joint_rig, topology


def run_bridge(feed, **kwargs):
    buf = io.BytesIO()
    context = foxglove.Context()
    writer = foxglove.open_mcap(buf, context=context)
    bridge = SceneBridge(context, **kwargs)
    for topic, m in feed:
        bridge.handle(topic, m, log_time=int(STAMP * 1e9) if np.isnan(m.stamp) else int(m.stamp * 1e9))
    writer.close()
    buf.seek(0)
    out = [(c.topic, s.name, m.data) for s, c, m in make_reader(buf).iter_messages()]
    return bridge, out


def test_mesh_before_its_topology_and_of_another_size_is_dropped_and_counted():
    topo = topology(V=500)
    good = msg.MeshVertices(vertices=np.zeros((500, 3), np.float32), stamp=STAMP + 1)
    bad = msg.MeshVertices(vertices=np.zeros((400, 3), np.float32), stamp=STAMP + 2)
    early = msg.MeshVertices(vertices=np.zeros((500, 3), np.float32), stamp=STAMP)
    bridge, out = run_bridge([("/mesh", early), ("/mesh/topology", topo), ("/mesh", good), ("/mesh", bad),
                              ("/mesh", good)])
    meshes = [d for t, _, d in out if t == "/mesh"]
    assert len(meshes) == 2
    assert bridge.dropped["/mesh"] == 2 and bridge.counts["/mesh"] == 2


def test_pose_of_another_rig_is_dropped_and_a_good_one_draws_rig_and_joint_frames():
    rig, pose = three_joint_rig(), quarter_turn_pose()
    wrong = msg.Pose(rig="other", rotations=np.tile([1.0, 0, 0, 0], (5, 1)).astype(np.float32),
                     root_translation=np.zeros(3, np.float32), joint_flags=np.zeros(5, np.uint8), stamp=STAMP)
    bridge, out = run_bridge([("/rig", rig), ("/pose", wrong), ("/pose", pose), ("/pose/raw", pose)])
    assert bridge.dropped["/rig"] == 1
    rigs = [d for t, _, d in out if t == "/rig"]
    assert len(rigs) == 1 and SceneUpdate.FromString(rigs[0]).entities[0].id == "rig"
    frames = {f.child_frame_id for t, _, d in out if t == "/tf" for f in FrameTransforms.FromString(d).transforms}
    assert {"rig/root", "rig/spine", "rig/arm", "character"} <= frames


def test_only_the_configured_skeleton_topics_are_drawn_and_the_camera_placed_once():
    sk = standing_skeleton()
    bridge, out = run_bridge([("/skeleton/truth", sk), ("/skeleton", sk), ("/skeleton", sk)],
                             skeleton_topics=("/skeleton",))
    assert [t for t, _, _ in out if t.startswith("/skeleton")] == ["/skeleton", "/skeleton"]
    cameras = [f for t, _, d in out if t == "/tf" for f in FrameTransforms.FromString(d).transforms
               if f.child_frame_id == "camera"]
    assert len(cameras) == 1


def test_with_the_websocket_server_only_subscribed_channels_are_converted(ws_client, ws_client_env, tmp_path):
    """The SDK's server is a sink of a channel only while a client subscribes to it: the bridge then
    converts nothing a client did not ask for (the reference client subscribes to /mesh only)."""
    from nodes.runtime.testing import Spawned, wait_until

    context = foxglove.Context()
    server = foxglove.start_server(context=context, port=0)
    bridge = SceneBridge(context)
    topo = topology(V=500)
    frame = msg.MeshVertices(vertices=np.zeros((500, 3), np.float32), stamp=STAMP)
    client = Spawned([*ws_client, f"ws://127.0.0.1:{server.port}", str(tmp_path), "/mesh", "--keep", "0"],
                     env={"NODE_PATH": ws_client_env["NODE_PATH"]})
    try:
        bridge.handle("/mesh/topology", topo)
        bridge.handle("/skeleton", standing_skeleton())
        bridge.handle("/mesh", frame)           # creates (advertises) the channel; nobody subscribed yet
        wait_until(lambda: bridge.channels["/mesh"].has_sinks(), 15, message="client subscribed to /mesh")
        for _ in range(3):
            bridge.handle("/mesh", frame)
            bridge.handle("/skeleton", standing_skeleton())
        client.wait_for_output('"k":3', timeout=15)
    finally:
        client.kill()
        server.stop()
    assert bridge.counts.get("/mesh") == 3
    assert "/skeleton" not in bridge.counts


def test_floor_is_where_the_first_mesh_frame_stands_and_the_skeleton_stands_on_it():
    topo = topology(V=500)
    topo.rest_vertices = topo.rest_vertices.copy()
    topo.rest_vertices[:, 1] = np.linspace(-1.0, 1.0, 500)          # rest pose lowest at -1.0
    first = topo.rest_vertices.copy()
    first[:, 1] += 0.3                                                # the first frame stands at -0.7
    sk = standing_skeleton()
    _, out = run_bridge([("/mesh/topology", topo), ("/skeleton", sk),
                         ("/mesh", msg.MeshVertices(vertices=first, stamp=STAMP)), ("/skeleton", sk)])
    last = [FrameTransforms.FromString(d).transforms for t, _, d in out if t == "/tf"][-1]
    by_child = {f.child_frame_id: f for f in last}
    assert abs(by_child["character"].translation.z - 0.7) < 1e-6     # world z = 0 at the first frame's feet
    lowest = float(sk.positions[[13, 14], 1].min())
    assert abs(by_child["camera"].translation.y - (-0.7 - lowest)) < 1e-6

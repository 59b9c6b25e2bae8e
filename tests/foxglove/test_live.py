"""The demo graph watched live by Foxglove's reference WebSocket client (npm @foxglove/ws-protocol):
it subscribes, receives SceneUpdate / RawImage / FrameTransforms / JSON messages that decode with
Foxglove's compiled schemas, and the character's vertices it receives are the graph's /mesh."""

from __future__ import annotations

import json

import numpy as np
import pytest
from foxglove_schemas_protobuf.CameraCalibration_pb2 import CameraCalibration
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.PointCloud_pb2 import PointCloud
from foxglove_schemas_protobuf.RawImage_pb2 import RawImage
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

pytestmark = pytest.mark.slow

SCHEMAS = {"foxglove.SceneUpdate": SceneUpdate, "foxglove.RawImage": RawImage,
           "foxglove.FrameTransforms": FrameTransforms, "foxglove.CameraCalibration": CameraCalibration,
           "foxglove.PointCloud": PointCloud}
EXPECTED = {"/mesh": "foxglove.SceneUpdate", "/skeleton": "foxglove.SceneUpdate",
            "/skeleton/filtered": "foxglove.SceneUpdate", "/rig": "foxglove.SceneUpdate",
            "/tf": "foxglove.FrameTransforms", "/depth": "foxglove.RawImage",
            "/depth/calibration": "foxglove.CameraCalibration", "/depth/points": "foxglove.PointCloud",
            "/diagnostics": "depthpuppet.Diagnostics"}


def decode(schema_name: str, data: bytes):
    m = SCHEMAS[schema_name]()
    m.ParseFromString(data)
    return m


def test_the_demo_ran_to_its_end(demo_run):
    assert demo_run.exit_code == 0, demo_run.launch_output[-3000:]
    # the graph may skip frames on a loaded machine (its stages read the newest); enough to compare
    assert len(demo_run.mesh) > 50, "the graph itself produced too few /mesh frames"


def test_channels_are_advertised_with_foxglove_schemas(demo_run):
    advertised = {e["topic"]: e for e in demo_run.events if e["event"] == "advertise"}
    for topic, schema in EXPECTED.items():
        assert topic in advertised, f"{topic} not advertised; got {sorted(advertised)}"
        assert advertised[topic]["schemaName"] == schema
        assert advertised[topic]["encoding"] == ("json" if schema.startswith("depthpuppet") else "protobuf")


def test_client_receives_decodable_scene_and_depth_messages(demo_run):
    depth_frames = {(m.timestamp.seconds, m.timestamp.nanos): m
                    for m in (decode("foxglove.RawImage", p.read_bytes()) for p in demo_run.saved("/depth"))}
    compared = 0
    for topic, schema in EXPECTED.items():
        saved = demo_run.saved(topic)
        assert saved, f"the client received nothing on {topic}"
        for path in saved:
            data = path.read_bytes()
            if schema == "depthpuppet.Diagnostics":
                assert json.loads(data)["node"]
                continue
            m = decode(schema, data)
            if topic == "/depth":
                assert (m.width, m.height, m.encoding, m.step) == (320, 240, "16UC1", 640)
                assert len(m.data) == 320 * 240 * 2
                assert np.frombuffer(m.data, "<u2").max() == 2000   # the Dummy device's disc at 2 m
            elif topic == "/depth/points":   # every 2nd pixel with a reading of the /depth frame it came from
                z = np.sort(np.frombuffer(m.data, "<f4").reshape(-1, 3)[:, 2])
                image = depth_frames.get((m.timestamp.seconds, m.timestamp.nanos))
                if image is not None:
                    pixels = np.frombuffer(image.data, "<u2").reshape(image.height, image.width)[::2, ::2]
                    np.testing.assert_allclose(z, np.sort(pixels[pixels > 0]) * 1e-3, rtol=1e-6)
                    compared += 1
            elif topic in ("/skeleton", "/skeleton/filtered"):
                (e,) = m.entities
                assert e.frame_id == "camera" and len(e.spheres) == 15
            elif topic == "/rig":
                assert m.entities[0].frame_id == "character" and len(m.entities[0].spheres) > 15
            elif topic == "/tf":
                assert {"character"} <= {t.child_frame_id for t in m.transforms}
    assert compared >= 10, "too few /depth/points messages with their /depth frame"
    # the whole take streamed, not a few frames: the client saw most of the graph's /mesh
    assert len(demo_run.messages("/mesh")) >= 0.5 * len(demo_run.mesh)


def test_character_vertices_received_match_the_graphs_mesh(demo_run):
    by_stamp = {int(round(m.stamp * 1e6)): m for m in demo_run.mesh}
    faces = demo_run.topology.faces
    matched = 0
    for path in demo_run.saved("/mesh"):
        (entity,) = decode("foxglove.SceneUpdate", path.read_bytes()).entities
        stamp_us = int(round((entity.timestamp.seconds + entity.timestamp.nanos * 1e-9) * 1e6))
        graph_mesh = by_stamp.get(stamp_us)
        if graph_mesh is None:   # the probe started after this frame or missed it
            continue
        (tri,) = entity.triangles
        received = np.array([(p.x, p.y, p.z) for p in tri.points])
        assert received.shape == graph_mesh.vertices.shape
        assert np.array_equal(received, graph_mesh.vertices.astype(np.float64))
        assert np.array_equal(np.asarray(tri.indices).reshape(-1, 3), faces)
        matched += 1
    assert matched >= 20, f"only {matched} received /mesh frames could be matched to the graph's"

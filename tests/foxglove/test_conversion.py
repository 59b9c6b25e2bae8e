"""The message mapping, decoded with Foxglove's own compiled schemas (foxglove-schemas-protobuf),
independently of the SDK that encoded it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from foxglove_schemas_protobuf.CameraCalibration_pb2 import CameraCalibration
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.LinePrimitive_pb2 import LinePrimitive
from foxglove_schemas_protobuf.RawImage_pb2 import RawImage
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from scipy.spatial.transform import Rotation

import messages as msg
from messages.joint_sets import NITE15_JOINTS
from nodes.foxglove import conversion as cv

STAMP = 1_797_000_000.25


def parse(cls, data: bytes):
    m = cls()
    m.ParseFromString(data)
    return m


def standing_skeleton(conf=None) -> msg.Skeleton:
    p = np.zeros((15, 3), np.float32)
    p[:, 1] = np.linspace(0.7, -0.9, 15)   # camera ~1 m above the floor
    p[:, 0] = np.linspace(-0.2, 0.2, 15)
    p[:, 2] = 2.5
    c = np.ones(15, np.float32) if conf is None else conf
    return msg.Skeleton(positions=p, confidence=c, user_id=3, stamp=STAMP)


def test_skeleton_scene_has_every_joint_and_the_nite_bones():
    conf = np.ones(15, np.float32)
    conf[NITE15_JOINTS.index("L_HAND")] = 0.0
    sk = standing_skeleton(conf)
    u = parse(SceneUpdate, cv.skeleton_scene(sk, "/skeleton"))
    (e,) = u.entities
    assert (e.id, e.frame_id) == ("/skeleton/3", "camera")
    assert e.timestamp.seconds == 1_797_000_000 and e.timestamp.nanos == 250_000_000
    centres = np.array([(s.pose.position.x, s.pose.position.y, s.pose.position.z) for s in e.spheres])
    np.testing.assert_allclose(centres, sk.positions, atol=1e-6)
    alphas = [s.color.a for s in e.spheres]
    assert alphas[NITE15_JOINTS.index("L_HAND")] < 0.5 and alphas[0] == pytest.approx(1.0)
    (line,) = e.lines
    assert line.type == LinePrimitive.LINE_LIST
    pairs = {tuple(sorted(p)) for p in np.array(line.indices).reshape(-1, 2).tolist()}
    j = NITE15_JOINTS.index
    for a, b in (("HEAD", "NECK"), ("L_ELBOW", "L_HAND"), ("R_KNEE", "R_FOOT"), ("TORSO", "L_HIP")):
        assert tuple(sorted((j(a), j(b)))) in pairs


def three_joint_rig() -> msg.Rig:
    # root at 1 m, a spine 0.5 m up, an arm 0.4 m along +x from the spine
    return msg.Rig(name="toy", joint_names=["root", "spine", "arm"], parents=np.array([-1, 0, 1], np.int32),
                   rest_positions=np.array([[0, 1, 0], [0, 1.5, 0], [0.4, 1.5, 0]], np.float32))


def quarter_turn_pose() -> msg.Pose:
    q = np.tile([1.0, 0, 0, 0], (3, 1)).astype(np.float32)
    q[1] = [math.sqrt(0.5), 0, 0, math.sqrt(0.5)]      # spine: +90° about z (w, x, y, z)
    return msg.Pose(rig="toy", rotations=q, root_translation=np.array([0.1, 0, 0], np.float32),
                    joint_flags=np.zeros(3, np.uint8), stamp=STAMP)


def test_rig_scene_draws_the_posed_joints_beside_the_character():
    u = parse(SceneUpdate, cv.rig_scene(three_joint_rig(), quarter_turn_pose(), side_offset=0.9))
    (e,) = u.entities
    assert e.frame_id == "character"
    got = np.array([(s.pose.position.x, s.pose.position.y, s.pose.position.z) for s in e.spheres])
    # by hand: root (0.1, 1, 0); spine 0.5 up from it; the arm's +x offset turned 90° about z -> +y
    expected = np.array([[0.1, 1.0, 0.0], [0.1, 1.5, 0.0], [0.1, 1.9, 0.0]]) - [0.9, 0, 0]
    np.testing.assert_allclose(got, expected, atol=1e-6)
    assert sorted(map(tuple, np.array(e.lines[0].indices).reshape(-1, 2).tolist())) == [(1, 0), (2, 1)]


def compose(transforms, frame: str):
    """World pose (R, t) of ``frame`` by walking the parent chain of decoded FrameTransforms."""
    by_child = {t.child_frame_id: t for t in transforms}
    R, t = np.eye(3), np.zeros(3)
    while frame in by_child:
        tf = by_child[frame]
        r = Rotation.from_quat([tf.rotation.x, tf.rotation.y, tf.rotation.z, tf.rotation.w]).as_matrix()
        tr = np.array([tf.translation.x, tf.translation.y, tf.translation.z])
        R, t = r @ R, r @ t + tr
        frame = tf.parent_frame_id
    assert frame == "world", f"chain ends at {frame!r}, not world"
    return R, t


def test_frame_transforms_chain_joint_frames_to_world():
    rig, pose = three_joint_rig(), quarter_turn_pose()
    tfs = parse(FrameTransforms, cv.frame_transforms(STAMP, (1.0, 2.0, 3.0), rig, pose, floor_y=-0.5)).transforms
    names = {t.child_frame_id for t in tfs}
    assert names == {"character", "camera", "rig/root", "rig/spine", "rig/arm"}
    # character (y up) in world (z up): the character's up is the world's +z
    R, t = compose(tfs, "character")
    np.testing.assert_allclose(R @ [0, 1, 0], [0, 0, 1], atol=1e-9)
    np.testing.assert_allclose(R @ [0, -0.5, 0] + t, [0, 0, 0], atol=1e-9)   # its floor is world z = 0
    # the arm frame's origin is the arm joint's posed position (0.1, 1.9, 0) in the character frame
    R_arm, t_arm = compose(tfs, "rig/arm")
    np.testing.assert_allclose(t_arm, R @ [0.1, 1.9, 0.0] + t, atol=1e-6)
    # and it is turned by the spine's quarter turn: its x axis is the character's +y
    np.testing.assert_allclose(R_arm @ [1, 0, 0], R @ [0, 1, 0], atol=1e-6)
    # the camera looks the other way from the character (a half turn about the vertical)
    R_cam, t_cam = compose(tfs, "camera")
    np.testing.assert_allclose(R_cam @ [0, 0, 1], R @ [0, 0, -1], atol=1e-9)
    np.testing.assert_allclose(t_cam, R @ [1.0, 2.0, 3.0] + t, atol=1e-9)


def test_camera_beside_puts_the_first_skeleton_on_the_floor_beside_the_character():
    sk = standing_skeleton()
    cam = np.array(cv.camera_beside(sk, side_offset=0.9, floor_y=-0.8, anchor=(0.2, 0.1)))
    # camera -> character: half turn about y, then the camera's position
    p = sk.positions * np.array([-1.0, 1.0, -1.0]) + cam
    pelvis = 0.5 * (p[9] + p[10])
    assert pelvis[0] == pytest.approx(1.1) and pelvis[2] == pytest.approx(0.1, abs=1e-6)
    assert min(p[13, 1], p[14, 1]) == pytest.approx(-0.8, abs=1e-6)
    nan = standing_skeleton()
    nan.positions = np.full((15, 3), np.nan, np.float32)
    with pytest.raises(ValueError):
        cv.camera_beside(nan)


def topology(V=500, F=900, seed=0) -> msg.MeshTopology:
    rng = np.random.default_rng(seed)
    return msg.MeshTopology(rig="toy", faces=rng.integers(0, V, (F, 3)).astype(np.int32),
                            rest_vertices=rng.normal(size=(V, 3)).astype(np.float32))


def test_mesh_scene_carries_every_vertex_exactly_and_the_faces():
    topo = topology()
    enc = cv.MeshSceneEncoder(topo)
    v = np.random.default_rng(1).normal(size=(500, 3)).astype(np.float32)
    v[0] = 0.0                                    # explicit zeros stay zeros
    for frame in range(2):                        # the encoder is reused frame after frame
        u = parse(SceneUpdate, enc.encode(v + frame, STAMP + frame))
        (e,) = u.entities
        assert (e.id, e.frame_id, e.timestamp.seconds) == ("character", "character", 1_797_000_000 + frame)
        (tri,) = e.triangles
        got = np.array([(p.x, p.y, p.z) for p in tri.points])
        assert np.array_equal(got, (v + frame).astype(np.float64))
        assert np.array_equal(np.array(tri.indices).reshape(-1, 3), topo.faces)
        assert tri.pose.orientation.w == 1.0 and tri.color.a == 1.0


def test_mesh_scene_rejects_frames_of_another_topology():
    enc = cv.MeshSceneEncoder(topology())
    with pytest.raises(ValueError, match="expected \\(500, 3\\)"):
        enc.encode(np.zeros((499, 3), np.float32), STAMP)
    bad = topology()
    bad.faces = bad.faces.copy()
    bad.faces[0, 0] = 500
    with pytest.raises(ValueError, match="outside"):
        cv.MeshSceneEncoder(bad)


def test_depth_image_is_16uc1_millimetres_with_its_calibration():
    depth = np.arange(48 * 64, dtype=np.uint16).reshape(48, 64)
    d = msg.DepthImage(depth=depth, fx=57.0, fy=58.0, cx=31.5, cy=23.5, stamp=STAMP)
    img = parse(RawImage, cv.depth_image(d))
    assert (img.width, img.height, img.encoding, img.step, img.frame_id) == (64, 48, "16UC1", 128, "camera")
    assert np.array_equal(np.frombuffer(img.data, "<u2").reshape(48, 64), depth)
    cal = parse(CameraCalibration, cv.camera_calibration(d))
    assert list(cal.K) == [57.0, 0.0, 31.5, 0.0, 58.0, 23.5, 0.0, 0.0, 1.0]
    assert (cal.width, cal.height) == (64, 48)


def test_diagnostics_json_lists_topics_as_items_for_message_paths():
    d = msg.Diagnostics(node="skin", pid=7, uptime=3.0, stamp=STAMP, stats={
        "published": {"/mesh": {"count": 90, "rate_hz": 30.0, "subscribers": 2}},
        "subscribed": {"/pose": {"count": 90, "rate_hz": 30.0, "missed": 1, "rejected": 0,
                                 "latency_ms": {"median": 4.5, "p99": 9.0}}},
        "cpu_s": 1.5, "rss_mb": 120.0, "weights": {"cached": True}})
    j = cv.diagnostics_json(d)
    assert j["node"] == "skin" and j["cpu_s"] == 1.5
    assert j["subscribed"] == [{"topic": "/pose", "count": 90, "rate_hz": 30.0, "missed": 1, "rejected": 0,
                                "latency_ms_median": 4.5, "latency_ms_p99": 9.0}]
    assert j["published"][0]["topic"] == "/mesh" and j["extra"] == {"weights_cached": True}
    assert set(j) <= set(cv.DIAGNOSTICS_JSON_SCHEMA["properties"])


def test_depth_points_back_project_through_the_intrinsics():
    from foxglove_schemas_protobuf.PointCloud_pb2 import PointCloud
    depth = np.zeros((48, 64), np.uint16)
    depth[10, 20] = 2000          # 2 m, left of and above the principal point in the image
    depth[30, 40] = 1000
    depth[31, 41] = 1500          # odd pixel: skipped with stride 2
    d = msg.DepthImage(depth=depth, fx=50.0, fy=40.0, cx=32.0, cy=24.0, stamp=STAMP)
    pc = parse(PointCloud, cv.depth_points(d, stride=2))
    assert pc.frame_id == "camera" and pc.point_stride == 12 and [f.name for f in pc.fields] == ["x", "y", "z"]
    xyz = np.frombuffer(pc.data, "<f4").reshape(-1, 3)
    # by hand: x = -(u - cx) z / fx (+x is the sensor's left), y = -(v - cy) z / fy (+y up)
    np.testing.assert_allclose(xyz, [[-(20 - 32) * 2.0 / 50, -(10 - 24) * 2.0 / 40, 2.0],
                                     [-(40 - 32) * 1.0 / 50, -(30 - 24) * 1.0 / 40, 1.0]], rtol=1e-6)

"""The skin node with real sockets: topology latched, one /mesh per /pose with the source stamp,
bad poses counted and dropped; and as a real process started by the CLI."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import messages as msg
from nodes.rig import load_rig
from nodes.runtime.testing import TopicProbe, TopicPublisher, spawn, spin_node, wait_until
from nodes.skin.node import SkinNode

RIG_DIR = __import__("pathlib").Path(__file__).resolve().parents[2] / "rigs" / "makehuman"


@pytest.fixture(scope="module")
def rig_copy(tmp_path_factory):
    """The shipped MakeHuman rig copied, so the weight cache is written outside the repo."""
    d = tmp_path_factory.mktemp("rig") / "makehuman"
    d.mkdir()
    for name in ("rig.yaml", "body.obj", "default_weights.mhw"):
        shutil.copy(RIG_DIR / name, d / name)
    return d / "rig.yaml"


def mesh_subscribed(node):
    """The probe's subscription reached the node's /mesh publisher (else a frame may be lost)."""
    wait_until(lambda: hasattr(node, "mesh_pub") and node.mesh_pub.subscriber_count >= 1, timeout=30)


def pose(rig, rotations=None, stamp=1.5, name=None):
    J = rig.n_joints
    q = np.tile(np.array([1, 0, 0, 0], np.float32), (J, 1)) if rotations is None else rotations
    return msg.Pose(rig=name or rig.name, rotations=q.astype(np.float32), root_translation=np.zeros(3, np.float32),
                    joint_flags=np.zeros(J, np.uint8), flags=0, stamp=stamp)


@pytest.mark.parametrize("skinning, weights", [("lbs", "heat"), ("dqs", "artist")])
def test_pose_in_mesh_out(rig_copy, skinning, weights):
    rig = load_rig(rig_copy)
    with spin_node(SkinNode, rig=str(rig_copy), skinning=skinning, normals=True, weights=weights) as node, \
            TopicProbe("/mesh/topology", msg.MeshTopology) as topo, \
            TopicProbe("/mesh", msg.MeshVertices) as mesh, \
            TopicPublisher("/pose", msg.Pose) as pub:
        t = topo.wait_for(1, timeout=30)[0]          # latched: we joined after it was published
        assert t.rig == "makehuman" and t.faces.shape == (26756, 3) and t.rest_vertices.shape == (13380, 3)
        pub.wait_for_subscribers(1, timeout=10)
        mesh_subscribed(node)

        pub.publish(pose(rig, stamp=10.25))
        rest_frame = mesh.wait_for(1, timeout=10)[0]
        assert rest_frame.stamp == 10.25
        assert rest_frame.vertices.dtype == np.float32
        np.testing.assert_allclose(rest_frame.vertices, t.rest_vertices, atol=1e-5)
        np.testing.assert_allclose(np.linalg.norm(rest_frame.normals, axis=1), 1, atol=1e-4)

        # bend the left elbow 90° about the character's x axis: the hand moves, the feet do not
        q = np.tile([1.0, 0, 0, 0], (rig.n_joints, 1))
        q[rig.index("lowerarm.L")] = Rotation.from_euler("x", 90, degrees=True).as_quat(scalar_first=True)
        pub.publish(pose(rig, q, stamp=11.0))
        bent = wait_until(lambda: [m for m in mesh.received if m.stamp == 11.0], timeout=10)[0]
        moved = np.linalg.norm(bent.vertices - t.rest_vertices, axis=1)
        hand_tip = np.argmax(t.rest_vertices[:, 0])                 # +x: the left fingertips
        feet = t.rest_vertices[:, 1] < -0.7
        assert moved[hand_tip] > 0.1
        assert moved[feet].max() < 1e-5
        # the fingertip turned about the elbow: its distance to the elbow is kept
        elbow = rig.rest_positions[rig.index("lowerarm.L")]
        assert abs(np.linalg.norm(bent.vertices[hand_tip] - elbow)
                   - np.linalg.norm(t.rest_vertices[hand_tip] - elbow)) < 1e-4


def test_bad_poses_are_counted_and_dropped_and_the_node_keeps_going(rig_copy):
    rig = load_rig(rig_copy)
    with spin_node(SkinNode, rig=str(rig_copy)) as node, \
            TopicProbe("/mesh", msg.MeshVertices) as mesh, TopicPublisher("/pose", msg.Pose) as pub:
        pub.wait_for_subscribers(1, timeout=30)
        mesh_subscribed(node)
        nan = np.full((rig.n_joints, 4), np.nan, np.float32)
        not_unit = np.full((rig.n_joints, 4), 2.0, np.float32)
        for bad in (pose(rig, name="someone_else", stamp=1), pose(rig, nan, stamp=2), pose(rig, not_unit, stamp=3)):
            pub.publish(bad)
        pub.publish(pose(rig, stamp=4.0))
        got = mesh.wait_for(1, timeout=10)
        wait_until(lambda: node.dropped["wrong_rig"] == 1 and node.dropped["invalid"] == 2, timeout=5)
        assert [m.stamp for m in got] == [4.0]


def test_second_start_reads_the_weight_cache(rig_copy):
    from nodes.skin.rig_weights import cache_path, rig_weights
    rig = load_rig(rig_copy)
    first = rig_weights(rig, "heat")
    assert cache_path(rig, "heat").is_file()
    second = rig_weights(rig, "heat")
    assert second.from_cache
    np.testing.assert_array_equal(first.indices, second.indices)
    np.testing.assert_array_equal(first.weights, second.weights)


def test_skin_node_as_a_process(rig_copy):
    with TopicProbe("/mesh/topology", msg.MeshTopology) as topo, \
            spawn(["depthpuppet", "run", "skin", "--param", f"rig={rig_copy}", "--param", "skinning=lbs"]) as proc:
        got = topo.wait_for(1, timeout=60)
        assert got[0].rest_vertices.shape == (13380, 3)
        assert proc.output is not None

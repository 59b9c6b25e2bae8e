"""Bad input: NaN/inf joints, all-zero frames, low confidence, foreign joint sets, bad rig files —
a flagged frame or a clear error, and the node keeps running."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

import messages as msg
from messages.joint_sets import J
from nodes.retarget import Retargeter
from nodes.retarget.node import RetargetNode
from nodes.rig import load_rig
from nodes.runtime.testing import TopicProbe, TopicPublisher, spawn, spin_node, wait_until

REPO = Path(__file__).resolve().parents[2]
RIG = REPO / "rigs" / "makehuman" / "rig.yaml"


@pytest.fixture(scope="module")
def rig():
    return load_rig(RIG)


def walker(n: int = 60) -> np.ndarray:
    """A performer (the rig's own rest landmarks, facing the sensor) swinging the left forearm."""
    from nodes.retarget.plan import camera_to_character
    r = load_rig(RIG)
    base = np.array([r.landmarks[k].position for k in msg.joint_sets.NITE15_JOINTS]) @ camera_to_character(r)
    base += [0.0, 0.0, 2.5]
    frames = np.repeat(base[None], n, axis=0)
    t = np.arange(n) / 30.0
    frames[:, J["L_HAND"], 2] -= 0.15 * np.sin(2 * np.pi * t)
    return frames


def test_nan_inf_joints_are_predicted_then_held_and_flagged(rig):
    rt = Retargeter(rig)
    P = walker(40)
    good = [rt.step(P[t], None, t / 30) for t in range(20)]
    bad = P[20].copy()
    bad[J["L_HAND"]] = np.nan
    bad[J["R_KNEE"], 1] = np.inf
    r = rt.step(bad, None, 20 / 30)
    assert np.isfinite(r.rotations).all()
    lower_l, lower_r = rig.index("lowerarm.L"), rig.index("lowerleg.R")
    assert r.joint_flags[lower_l] & msg.FLAG_INVALID_INPUT and r.joint_flags[lower_l] & msg.FLAG_PREDICTED
    assert r.joint_flags[lower_r] & msg.FLAG_INVALID_INPUT
    assert not r.joint_flags[rig.index("lowerarm.R")]          # unaffected joints stay clean
    assert r.flags & msg.FLAG_INVALID_INPUT
    # Long gaps: prediction stops after predict_s and the joint is held.
    for t in range(21, 35):
        r = rt.step(bad, None, t / 30)
    assert r.joint_flags[lower_l] & msg.FLAG_HELD and np.isfinite(r.rotations).all()
    assert good[-1].flags == 0


def test_all_zero_frames_are_predicted_then_held_flagged(rig):
    rt = Retargeter(rig)
    P = walker(10)
    last = [rt.step(P[t], None, t / 30) for t in range(10)][-1]
    r = rt.step(np.zeros((15, 3)), np.zeros(15), 10 / 30)
    assert r.flags & msg.FLAG_PREDICTED and r.flags & msg.FLAG_INVALID_INPUT
    assert (r.joint_flags & msg.FLAG_INVALID_INPUT).all()
    assert np.abs(r.rotations - last.rotations).max() < 0.05      # one frame of extrapolation
    for t in range(11, 30):
        r = rt.step(np.zeros((15, 3)), np.zeros(15), t / 30)
    assert r.flags & msg.FLAG_HELD and np.isfinite(r.rotations).all()
    # Before any good frame there is nothing to hold: the rest pose, flagged.
    first = Retargeter(rig).step(np.full((15, 3), np.nan), None, 0.0)
    assert first.flags & msg.FLAG_HELD
    np.testing.assert_allclose(first.rotations[:, 0], 1.0)


def test_low_confidence_joints_follow_the_policy(rig):
    P = walker(30)
    conf = np.ones((30, 15))
    conf[20:, J["L_HAND"]] = 0.0
    held = Retargeter(rig, low_confidence="hold")
    used = Retargeter(rig, low_confidence="use")
    for t in range(30):
        rh = held.step(P[t], conf[t], t / 30)
        ru = used.step(P[t], conf[t], t / 30)
    j = rig.index("lowerarm.L")
    assert rh.joint_flags[j] & msg.FLAG_HELD and rh.joint_flags[j] & msg.FLAG_LOW_CONFIDENCE
    assert ru.joint_flags[j] & msg.FLAG_LOW_CONFIDENCE and not ru.joint_flags[j] & msg.FLAG_HELD
    # 'hold' kept frame 19's forearm; 'use' followed the sensor.
    assert not np.allclose(rh.rotations[j], ru.rotations[j], atol=1e-3)


def test_time_going_backwards_restarts_cleanly(rig):
    rt = Retargeter(rig)
    P = walker(20)
    for t in range(20):
        rt.step(P[t], None, 100 + t / 30)
    r = rt.step(P[0], None, 100.0)          # a bag looped
    assert np.isfinite(r.rotations).all() and not r.flags & msg.FLAG_INVALID_INPUT


def _skeleton(p, stamp, joint_set="nite15"):
    return msg.Skeleton(joint_set=joint_set, positions=p.astype(np.float32),
                        confidence=np.ones(len(p), np.float32), stamp=stamp)


def test_node_keeps_running_through_bad_input_and_latches_the_rig():
    P = walker(10)
    with TopicProbe("/pose/raw", msg.Pose) as poses, spin_node(RetargetNode, rig=str(RIG)) as node, \
            TopicPublisher("/skeleton", msg.Skeleton) as pub:
        pub.wait_for_subscribers(1)
        wait_until(lambda: node.pub.subscriber_count >= 1, 10.0, message="probe subscribed to /pose/raw")
        stamp0 = time.time()
        pub.publish(_skeleton(P[0], stamp0))
        pub.publish(_skeleton(np.zeros((20, 3)), stamp0 + 0.01, joint_set="kinect20"))   # unmappable
        bad = P[1].copy()
        bad[J["HEAD"]] = np.nan
        pub.publish(_skeleton(bad, stamp0 + 0.02))
        pub.publish(_skeleton(np.zeros((15, 3)), stamp0 + 0.03))                          # all zero
        pub.publish(_skeleton(P[2], stamp0 + 0.04))
        got = poses.wait_for(4, timeout=10.0)
        assert [m.stamp for m in got] == [stamp0, stamp0 + 0.02, stamp0 + 0.03, stamp0 + 0.04]
        assert got[0].rig == "makehuman" and got[0].rotations.shape == (19, 4)
        assert got[1].flags & msg.FLAG_INVALID_INPUT and got[2].flags & msg.FLAG_INVALID_INPUT
        assert got[2].flags & (msg.FLAG_PREDICTED | msg.FLAG_HELD)
        assert got[3].flags == 0
        wait_until(lambda: node.dropped == 1, 5.0, message="foreign joint set counted")
        assert node.diagnostics_extra["dropped"] == 1
        # A late joiner still gets the rig.
        with TopicProbe("/rig", msg.Rig) as rigs:
            r = rigs.wait_for(1, timeout=5.0)[0]
        assert r.name == "makehuman" and len(r.joint_names) == 19


def test_bad_rig_file_parameter_is_one_line_and_exit_2(tmp_path):
    bad = tmp_path / "rig.yaml"
    bad.write_text(RIG.read_text().replace("parent: lowerarm.L", "parent: forearm.L"))
    with spawn(["depthpuppet", "run", "retarget", "--param", f"rig={bad}"]) as proc:
        assert proc.wait(30) == 2
    lines = [ln for ln in proc.output.splitlines() if ln.strip()]
    assert any(str(bad) in ln and "unknown joint 'forearm.L'" in ln for ln in lines), proc.output
    assert "Traceback" not in proc.output


def test_retarget_as_a_real_process_publishes_poses_with_source_stamps():
    P = walker(5)
    with spawn(["depthpuppet", "run", "retarget", "--param", "rig=rigs/humanoid/rig.yaml",
                "--param", "method=paper"]) as proc, \
            TopicProbe("/pose/raw", msg.Pose) as poses, TopicPublisher("/skeleton", msg.Skeleton) as pub:
        pub.wait_for_subscribers(1, timeout=30.0)

        def warmed_up():            # until the process's /pose/raw reaches the probe
            pub.publish(_skeleton(P[0], 1.0))
            return poses.received
        wait_until(warmed_up, 30.0, interval=0.2, message="first pose from the retarget process")
        for k in range(5):
            pub.publish(_skeleton(P[k], 1000.0 + k))
        wait_until(lambda: len([m for m in poses.received if m.stamp >= 1000.0]) >= 5, 20.0,
                   message="five poses from the retarget process")
        got = [m for m in poses.received if m.stamp >= 1000.0]
        assert [m.stamp for m in got] == [1000.0 + k for k in range(5)]
        assert all(m.rig == "humanoid" and m.rotations.shape == (19, 4) for m in got)
        assert proc.popen.poll() is None


def test_node_publishes_its_floor_estimate_and_a_depth_floor_wins():
    """/floor: the retarget's estimate from the skeleton (source "skeleton", latched) until a
    measured floor (a depth tracker's) arrives; then that one is used and shown in /diagnostics."""
    from scipy.spatial.transform import Rotation

    from nodes.retarget.node import RetargetNode as Node
    from tests.retarget.motions import walk
    rig = load_rig(RIG)
    P, _ = walk(rig, 10.0, turn_at=5.0)
    cam = Rotation.from_euler("x", -6.0, degrees=True).as_matrix()
    P = P @ cam.T
    with TopicProbe("/floor", msg.FloorPlane) as floors, TopicProbe("/pose/raw", msg.Pose) as poses, \
            spin_node(Node, rig=str(RIG)) as node, TopicPublisher("/skeleton", msg.Skeleton) as pub, \
            TopicPublisher("/floor", msg.FloorPlane) as depth:
        pub.wait_for_subscribers(1)
        wait_until(lambda: node.floor_pub.subscriber_count >= 1 and node.pub.subscriber_count >= 1, 10.0,
                   message="probes subscribed")
        stamp0 = time.time()
        for t in range(len(P)):            # in chunks the node's queue holds: nothing is dropped
            pub.publish(_skeleton(P[t], stamp0 + t / 30))
            if t % 50 == 49:
                poses.wait_for(t + 1, timeout=20.0)
        poses.wait_for(len(P), timeout=20.0)
        wait_until(lambda: any(f.source == "skeleton" and f.confidence > 0.5
                               and np.degrees(np.arccos(min(1.0, float(f.normal @ (cam @ [0, 1, 0]))))) < 1.5
                               for f in floors.received), 20.0, message="a skeleton floor within 1.5°")
        n = Rotation.from_euler("x", -5.0, degrees=True).apply([0.0, 1.0, 0.0]).astype(np.float32)
        depth.wait_for_subscribers(1)
        depth.publish(msg.FloorPlane(normal=n, offset=1.1, confidence=0.9, source="depth", stamp=stamp0 + 11))
        wait_until(lambda: node.diagnostics_extra.get("floor", {}).get("source") == "depth", 10.0,
                   message="the depth floor is used")
        assert node.retargeter.floor_source == "depth"
        assert np.allclose(node.retargeter.up_cam, n, atol=1e-6)

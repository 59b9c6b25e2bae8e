"""The filter node over real sockets: /pose/raw → /pose and /skeleton → /skeleton/filtered,
with bad input (NaN, non-unit quaternions, time going backwards, sequence gaps) flagged, not fatal."""

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import messages as msg
from messages.joint_sets import J
from nodes.filter.node import FilterNode
from nodes.filter.joint_consistency import unswap
from nodes.runtime.testing import TopicProbe, TopicPublisher, spawn, spin_node, wait_until

from .synthetic import angle_between, moving_skeleton

T0 = 1_700_000_000.0


def uniform_poses(n, joints=3):
    t = np.arange(n) / 30.0
    q = np.empty((n, joints, 4))
    for j in range(joints):
        axis = np.eye(3)[j % 3]
        q[:, j] = (Rotation.from_rotvec([0.2 * j, 0.1, 0]) * Rotation.from_rotvec((2.0 * t)[:, None] * axis)
                   ).as_quat(scalar_first=True)
    root = np.c_[0.3 * t, 0.9 + 0 * t, 0 * t]
    return q, root


def pose(q, root, stamp):
    return msg.Pose(rig="test", rotations=q.astype(np.float32), root_translation=root.astype(np.float32),
                    joint_flags=np.zeros(len(q), np.uint8), flags=0, stamp=stamp)


def connect(pub, probe, node):
    pub.wait_for_subscribers(1, timeout=10)
    wait_until(probe.connected, 10, message="probe connected")
    wait_until(lambda: node.pub.subscriber_count >= 1, 10, message="filter output subscribed")


def test_pose_stream_is_smoothed_delayed_by_lag_and_keeps_stamps():
    q, root = uniform_poses(40)
    with spin_node(FilterNode, input="pose", lag=2, window=9) as node, \
            TopicProbe("/pose", msg.Pose) as probe, TopicPublisher("/pose/raw", msg.Pose) as pub:
        connect(pub, probe, node)
        for i in range(40):
            pub.publish(pose(q[i], root[i], T0 + i / 30))
        out = probe.wait_for(38, timeout=10)
    assert [m.stamp for m in out] == pytest.approx([T0 + i / 30 for i in range(38)])
    got = np.array([m.rotations for m in out], dtype=float)
    assert np.degrees(angle_between(got, q[:38])).max() < 0.01      # uniform motion: exact (float32)
    assert np.abs(np.array([m.root_translation for m in out]) - root[:38]).max() < 1e-5
    assert all(m.flags == 0 for m in out)


def test_bad_pose_input_is_flagged_or_dropped_and_the_node_keeps_going():
    q, root = uniform_poses(40)
    with spin_node(FilterNode, input="pose", lag=0) as node, \
            TopicProbe("/pose", msg.Pose) as probe, TopicPublisher("/pose/raw", msg.Pose) as pub:
        connect(pub, probe, node)
        stamps = [T0 + i / 30 for i in range(40)]
        for i in range(40):
            qi, ri = q[i].copy(), root[i].copy()
            if i == 10:
                qi[1] = np.nan
            if i == 12:
                qi[2] *= 3.0
            if i == 14:
                ri[:] = np.inf
            if i == 20:   # a stale frame from the past (time going backwards): dropped
                pub.publish(pose(qi, ri, stamps[15]))
                continue
            if i == 25:   # frames 25..27 never arrive (a gap in sequence numbers and time)
                pub.node.pub.seq += 3
                continue
            if i in (26, 27):
                continue
            pub.publish(pose(qi, ri, stamps[i]))
        out = probe.wait_for(36, timeout=10)
        wait_until(lambda: node.diagnostics_extra["filter"].get("published", 0) >= 36, 5)
        diag = node.diagnostics_extra["filter"]
    by_stamp = {round(m.stamp - T0, 4): m for m in out}
    assert len(out) == 36                     # 40 − frame 20 (sent stale instead) − frames 25..27
    m10, m12, m14 = (by_stamp[round(stamps[k] - T0, 4)] for k in (10, 12, 14))
    assert m10.flags & msg.FLAG_INVALID_INPUT and m10.joint_flags[1] & msg.FLAG_PREDICTED
    assert m12.joint_flags[2] & msg.FLAG_INVALID_INPUT and not m12.joint_flags[2] & msg.FLAG_PREDICTED
    assert m14.flags & msg.FLAG_INVALID_INPUT
    assert by_stamp[round(stamps[28] - T0, 4)].flags & msg.FLAG_GAP
    for m in out:
        assert np.isfinite(m.rotations).all() and np.isfinite(m.root_translation).all()
        np.testing.assert_allclose(np.linalg.norm(m.rotations, axis=1), 1.0, atol=1e-5)
    assert sum(diag["dropped"].values()) == 1
    assert diag["gap_frames"] == 4            # frame 20 (its stale copy was dropped) and 25..27


def test_skeleton_mode_undoes_a_swap_and_predicts_a_garbage_frame():
    truth = moving_skeleton(60, seed=11)
    x = truth.copy()
    x[30] = unswap(x[30], np.array([J["L_SHOULDER"], J["L_ELBOW"], J["L_HAND"]]))
    x[40] = truth[40].mean(axis=0) + np.random.default_rng(0).normal(scale=0.5, size=(15, 3))
    with spin_node(FilterNode, input="skeleton", lag=3, predicted_confidence=0.0) as node, \
            TopicProbe("/skeleton/filtered", msg.Skeleton) as probe, \
            TopicPublisher("/skeleton", msg.Skeleton) as pub:
        connect(pub, probe, node)
        for i in range(60):
            pub.publish(msg.Skeleton(positions=x[i].astype(np.float32), confidence=np.ones(15, np.float32),
                                     stamp=T0 + i / 30))
        # a joint set the filter cannot check is dropped, not fatal
        pub.publish(msg.Skeleton(joint_set="kinect20", positions=np.zeros((20, 3), np.float32),
                                 confidence=np.ones(20, np.float32), stamp=T0 + 2.1))
        out = probe.wait_for(57, timeout=10)
        wait_until(lambda: node.diagnostics_extra["filter"]["dropped"], 5)
    y = np.array([m.positions for m in out])
    assert np.linalg.norm(y - truth[:57], axis=2).max() < 0.03
    assert (out[40].confidence == 0).all() and (out[30].confidence == 1).all()
    # Skeleton v2 says what the filter did, per joint: the garbage frame rejected and predicted,
    # the swapped arm flagged as an outlier, clean frames without flags
    assert (out[40].joint_flags & msg.FLAG_PREDICTED).all() and (out[40].joint_flags & msg.FLAG_OUTLIER).all()
    assert out[30].joint_flags[J["L_ELBOW"]] & msg.FLAG_OUTLIER
    assert not out[10].joint_flags.any()


def test_defaults_are_the_shipped_graphs_clean_node():
    """`node: filter` without parameters is what every shipped graph runs before retarget."""
    from nodes.runtime.launch import load_launch
    from nodes.runtime.params import validate
    repo = Path(__file__).resolve().parents[2]
    defaults = validate(FilterNode.parameters, {}, "defaults")
    for graph in ("demo.yaml", "live.yaml", "replay.yaml"):
        args = {"bag": "x.mcap"} if graph == "replay.yaml" else {}
        nodes = [n for n in load_launch(repo / "launch" / graph, args).nodes if n.node_type == "filter"]
        assert [n.name for n in nodes] == ["clean"], graph
        p = validate(FilterNode.parameters, nodes[0].params, graph)
        assert p.input == defaults.input == "skeleton" and p.lag == defaults.lag == 4


def test_bad_parameter_is_one_line_and_exit_2():
    with spawn(["depthpuppet", "run", "filter", "--param", "window=10", "--param", "lag=10"]) as p:
        assert p.wait(30) == 2
        text = p.output.strip()
    assert text.splitlines()[-1] == "depthpuppet: node 'filter': parameter 'lag': expected < window (10), got 10"
    assert "Traceback" not in text

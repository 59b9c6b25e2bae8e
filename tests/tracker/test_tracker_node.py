"""The tracker node with real sockets: simulated depth, bad frames, OpenNI2's Dummy device, the live graph."""

from __future__ import annotations

import signal
from pathlib import Path

import numpy as np
import pytest

import messages as msg
from messages.joint_sets import J
from nodes.runtime.testing import TopicProbe, TopicPublisher, spawn, spin_node, wait_until
from nodes.tracker.node import TrackerNode

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"
CLIP = DATA / "mocap" / "cmu_ccrig" / "002_09.bvh"
needs_data = pytest.mark.skipif(not CLIP.exists(), reason="../shared/data is absent")


def _depth(image, fx=286.0, fy=286.0, cx=160.0, cy=120.0, stamp=0.0):
    return msg.DepthImage(depth=image, fx=fx, fy=fy, cx=cx, cy=cy, stamp=stamp)


@pytest.fixture(scope="module")
def frames():
    if not CLIP.exists():
        pytest.skip("../shared/data is absent")
    from nodes.depth_sim import simulate_clip
    out = []
    for i, f in enumerate(simulate_clip(CLIP, "rigs/riggedfigure/rig.yaml", seed=12)):
        if i >= 12:
            break
        out.append(f)
    return out


def _tracker_stats(node):
    return node.diagnostics_extra.get("tracker", {})


def test_node_tracks_simulated_depth_and_survives_bad_frames(frames):
    with TopicProbe("/skeleton", msg.Skeleton) as skel, TopicProbe("/floor", msg.FloorPlane) as floor, \
            TopicPublisher("/depth", msg.DepthImage) as pub, spin_node(TrackerNode, mode="always") as node:
        pub.wait_for_subscribers(1)
        skel.wait_connected()
        bad = [np.zeros((240, 320), np.uint16),                          # all zeros
               np.full((240, 320), 65535, np.uint16),                     # saturated garbage
               np.random.default_rng(0).integers(0, 65535, (240, 320)).astype(np.uint16),  # noise
               np.zeros((10, 7), np.uint16)]                              # wrong size
        sent = 0
        for i, f in enumerate(frames):
            pub.publish(_depth(f.depth, stamp=float(i)))
            sent += 1
            if i < len(bad):
                pub.publish(_depth(bad[i], stamp=i + 0.5))
            wait_until(lambda: _tracker_stats(node).get("frames", 0) + _tracker_stats(node).get("bad_frames", 0)
                       >= sent + min(i + 1, len(bad)), 30, message="frame processed")
        # (NaN intrinsics cannot be sent: the wire format refuses them)
        pub.publish(_depth(frames[0].depth, fx=-1.0))                    # impossible focal length
        pub.publish(_depth(frames[0].depth, cx=900.0))                   # principal point off the image
        wait_until(lambda: _tracker_stats(node).get("bad_frames", 0) >= 4, 20, message="bad frames counted")
        got = skel.wait_for(6, timeout=30)
        fl = floor.wait_for(1, timeout=10)[-1]
        stats = _tracker_stats(node)
    # zeros, wrong size, focal length, principal point; saturated and noise frames are tracked (no user)
    assert stats["bad_frames"] == 4, stats
    assert stats["dropped"] == {"empty": 1, "size": 1, "intrinsics": 2}, stats["dropped"]
    assert stats["initialisation"].startswith("automatic")
    for m in got:
        assert m.joint_set == "nite15" and m.positions.shape == (15, 3) and m.confidence.shape == (15,)
    truth = {float(i): f.truth for i, f in enumerate(frames)}
    torso_err = [np.linalg.norm(m.positions[J["TORSO"]] - truth[m.stamp][J["TORSO"]]) for m in got if m.stamp in truth]
    assert np.median(torso_err) < 0.2
    assert fl.source == "depth" and fl.normal[1] > 0.95 and fl.offset == pytest.approx(1.0, abs=0.1)


def test_openni2_dummy_device_no_user_no_errors():
    """The real OpenNI2 Dummy device (a moving disc, no person): frames tracked, no user, no error."""
    with TopicProbe("/diagnostics", msg.Diagnostics) as diag, TopicProbe("/skeleton", msg.Skeleton) as skel, \
            spawn(["depthpuppet", "run", "tracker", "-p", "mode=always"]) as tracker, \
            spawn(["depthpuppet", "run", "sensor_openni2", "-p", "uri=dummy", "-p", "skeleton=off"]) as sensor:
        def tracker_frames():
            stats = [m.stats.get("tracker") for m in diag.received if m.node == "tracker"]
            return stats and stats[-1] and stats[-1].get("frames", 0) >= 60 and stats[-1]
        stats = wait_until(tracker_frames, 60, message="tracker processed 60 Dummy frames")
        for p in (sensor, tracker):
            p.popen.send_signal(signal.SIGINT)
            assert p.wait(15) == 0, p.output
    assert stats["users"] == 0 and stats.get("published", 0) == 0 and stats.get("tracking", 0) == 0, stats
    assert stats.get("bad_frames", 0) == 0
    assert not skel.received
    assert "Traceback" not in tracker.output and "ERROR" not in tracker.output, tracker.output


@needs_data
@pytest.mark.slow
def test_live_graph_from_the_depth_simulator_to_the_viewer(tmp_path):
    """depth_sim → tracker → filter → retarget → filter → skin → headless viewer, real processes."""
    out = tmp_path / "frames"
    with TopicProbe("/skeleton", msg.Skeleton) as skel, TopicProbe("/skeleton/truth", msg.Skeleton) as truth, \
            TopicProbe("/mesh", msg.MeshVertices, queue=50) as mesh, TopicProbe("/floor", msg.FloorPlane) as floor, \
            spawn(["depthpuppet", "launch", "launch/live.yaml", "source:=sim", f"clip:={CLIP}",
                   "headless:=true", f"out:={out}", "frames:=true", "seed:=21"]) as launch:
        wait_until(lambda: len(mesh.received) >= 30 or launch.popen.poll() is not None, 240,
                   message="30 /mesh frames from the live graph")
        # the viewer renders at the lowest CPU priority: on a loaded machine its frames come later
        wait_until(lambda: len(list(out.glob("frame_*.png"))) >= 5 or launch.popen.poll() is not None, 180,
                   message="5 frames drawn by the headless viewer")
        drawn = len(list(out.glob("frame_*.png")))
        launch.popen.send_signal(signal.SIGINT)
        code = launch.wait(30)
    assert len(mesh.received) >= 30, launch.output
    assert code == 0, launch.output
    assert "Traceback" not in launch.output
    # the tracker's skeleton follows the simulator's truth (same stamps)
    by_stamp = {m.stamp: m.positions for m in truth.received}
    pairs = [(m.positions, by_stamp[m.stamp]) for m in skel.received if m.stamp in by_stamp]
    assert len(pairs) >= 20
    torso = [np.linalg.norm(a[J["TORSO"]] - b[J["TORSO"]]) for a, b in pairs]
    assert np.median(torso) < 0.25
    assert any(f.source == "depth" for f in floor.received)
    assert drawn >= 5, launch.output

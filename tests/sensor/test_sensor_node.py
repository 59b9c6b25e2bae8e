"""The sensor_openni2 node against the real OpenNI2 runtime and its Dummy device."""

from __future__ import annotations

import math
import signal
import time

import numpy as np
import pytest

import messages as msg
from nodes.sensor import library
from nodes.runtime.testing import TopicProbe, spawn, spin_node, wait_until
from nodes.sensor.node import SensorOpenNI2Node

#: The Dummy device reports no field of view; the node assumes the PS1080's, whose focal length
#: at 640x480 is the well-known 575.8 px — so 287.9 px at the Dummy's 320x240.
DUMMY_FX = 575.816 / 2


def _disc_centre(depth: np.ndarray) -> tuple[float, float]:
    v, u = np.nonzero(depth)
    return float(u.mean()), float(v.mean())


def test_dummy_depth_arrives_at_30hz_with_shape_and_intrinsics():
    with TopicProbe("/depth", msg.DepthImage) as probe, spin_node(SensorOpenNI2Node, uri="dummy", skeleton="off"):
        got = probe.wait_for(70, timeout=15)[10:]  # skip the first frames (connection set-up)
    for m in got:
        assert m.depth.shape == (240, 320) and m.depth.dtype == np.uint16
        assert (m.fx, m.fy, m.cx, m.cy) == pytest.approx((DUMMY_FX, DUMMY_FX, 160.0, 120.0), abs=0.01)
        assert m.frame_id == "camera"
    stamps = np.array([m.stamp for m in got])
    published = np.array([m.pub_time for m in got])
    assert np.all(np.diff(stamps) > 0)
    assert np.median(np.diff(stamps)) == pytest.approx(1 / 30, abs=0.002)      # the device's clock
    assert np.median(np.diff(published)) == pytest.approx(1 / 30, abs=0.005)   # what the graph sees
    assert abs(stamps[-1] - time.time()) < 5.0  # stamps are Unix time
    # the Dummy device's moving disc: some pixels at 2 m, and it moves
    assert all(m.depth.max() == 2000 and np.count_nonzero(m.depth) > 100 for m in got)
    centres = {_disc_centre(m.depth) for m in got}
    assert len(centres) > 10


def test_color_is_published_when_asked():
    with TopicProbe("/color", msg.ColorImage) as probe, \
            spin_node(SensorOpenNI2Node, uri="dummy", color=True, skeleton="off"):
        got = probe.wait_for(15, timeout=10)
    assert all(m.rgb.shape == (240, 320, 3) and m.rgb.dtype == np.uint8 for m in got)
    assert got[-1].fx == pytest.approx(DUMMY_FX, abs=0.01)


def test_fov_parameter_sets_the_intrinsics():
    with TopicProbe("/depth", msg.DepthImage) as probe, \
            spin_node(SensorOpenNI2Node, uri="dummy", skeleton="off", fov=[60.0, 49.5]):
        m = probe.wait_for(3, timeout=10)[-1]
    assert m.fx == pytest.approx(160 / math.tan(math.radians(30)), rel=1e-6)
    assert m.fy == pytest.approx(120 / math.tan(math.radians(24.75)), rel=1e-6)


def test_silent_device_is_reopened_and_frames_resume():
    """A live device that stops delivering (as when unplugged) is closed and reopened."""
    with TopicProbe("/depth", msg.DepthImage) as probe, \
            spin_node(SensorOpenNI2Node, uri="dummy", skeleton="off", reconnect=0.2) as node:
        probe.wait_for(5, timeout=10)
        library.call(node.sensor.streams["depth"].stop)  # the device goes quiet
        silent_from = time.monotonic()
        wait_until(lambda: node.reader.reconnects == 1, timeout=10, message="reconnect")
        n = len(probe.received)
        got = probe.wait_for(n + 10, timeout=10)
        assert time.monotonic() - silent_from > 2.0  # it waited for the silence threshold
    stamps = [m.stamp for m in got]
    assert all(b > a for a, b in zip(stamps, stamps[1:]))  # the clock re-anchored, never backwards


def test_process_exits_promptly_on_sigint_and_says_nite_is_missing_once():
    with TopicProbe("/depth", msg.DepthImage) as probe, \
            spawn(["depthpuppet", "run", "sensor_openni2", "-p", "uri=dummy"], env={"NITE2_REDIST64": ""}) as p:
        probe.wait_for(10, timeout=20)
        p.popen.send_signal(signal.SIGINT)
        t0 = time.monotonic()
        code = p.wait(10)
        elapsed = time.monotonic() - t0
    assert code == 0, p.output
    assert elapsed < 2.0
    assert p.output.count("NiTE2 not found") == 1
    assert "Traceback" not in p.output


def test_bag_recorder_records_depth_from_the_node(tmp_path):
    """/depth of the live node into an MCAP bag with the bag recorder, both real processes."""
    from nodes.bag.bagfile import BagReader
    from nodes.runtime.discovery import Directory
    from nodes.runtime.testing import wait_until
    bag = tmp_path / "live.mcap"
    with TopicProbe("/depth", msg.DepthImage) as probe, \
            spawn(["depthpuppet", "bag", "record", "/depth", "-o", str(bag)]) as rec:
        # the recorder is a process that takes a while to start on a loaded machine: wait for it
        wait_until(lambda: any("/depth" in r.subscribes and r.node_type == "record" for r in Directory().records()),
                   30, message="recorder subscribed to /depth")
        with spawn(["depthpuppet", "run", "sensor_openni2", "-p", "uri=dummy", "-p", "skeleton=off"]) as sensor:
            probe.wait_for(40, timeout=20)
            sensor.popen.send_signal(signal.SIGINT)
            assert sensor.wait(10) == 0, sensor.output
        rec.popen.send_signal(signal.SIGINT)
        assert rec.wait(10) == 0, rec.output
        published = {m.seq: m for m in probe.received}
    got = [m.decode() for m in BagReader(bag).messages()]
    assert len(got) >= 30
    for m in got:
        assert isinstance(m, msg.DepthImage) and m.depth.shape == (240, 320)
        if m.seq in published:  # the same frame as a live subscriber saw: bit-exact
            assert np.array_equal(m.depth, published[m.seq].depth) and m.stamp == published[m.seq].stamp
    assert sum(m.seq in published for m in got) >= 20

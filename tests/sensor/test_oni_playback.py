"""A recording of the Dummy device, made with OpenNI2's recorder, played back through the node
and converted to a bag: every frame, losslessly, with the recorded timing."""

from __future__ import annotations

import json

import numpy as np
import pytest

import messages as msg
from nodes.bag.bagfile import BagReader
from nodes.sensor import oni_file
from nodes.sensor.recording import oni_to_bag, record_oni
from nodes.runtime.testing import TopicProbe, spawn, spin_node, wait_until
from nodes.sensor.node import SensorOpenNI2Node


def _as_run_of(played: list[np.ndarray], live: list[np.ndarray]) -> None:
    """``played`` is a contiguous run of ``live`` (bit-exact: the depth codec is lossless)."""
    first = next(k for k, img in enumerate(live) if np.array_equal(img, played[0]))
    assert len(live) - first >= len(played)
    for k, img in enumerate(played):
        assert np.array_equal(img, live[first + k]), f"frame {k} differs"


def test_recording_played_through_the_node_delivers_every_frame(recording):
    path, live = recording
    n = oni_file.inspect(path).streams[1].frames
    with TopicProbe("/depth", msg.DepthImage) as probe, \
            spin_node(SensorOpenNI2Node, uri=str(path), skeleton="off", wait_for=["/depth"]) as node:
        got = probe.wait_for(n, timeout=15)
        wait_until(lambda: node.stopping, timeout=5, message="node exits at the end of the recording")
    assert node.exit_code == 0
    assert len(got) == n
    _as_run_of([m.depth for m in got], live)
    dt = np.diff([m.stamp for m in got])
    assert np.all(dt > 0) and np.median(dt) == pytest.approx(1 / 30, abs=1e-3)  # the recorded timing
    played_for = got[-1].pub_time - got[0].pub_time
    assert played_for == pytest.approx((n - 1) / 30, rel=0.25)  # rate 1.0 plays in real time


def test_rate_zero_plays_as_fast_as_read_without_skipping(recording):
    path, live = recording
    n = oni_file.inspect(path).streams[1].frames
    with TopicProbe("/depth", msg.DepthImage) as probe, \
            spin_node(SensorOpenNI2Node, uri=str(path), skeleton="off", rate=0.0, wait_for=["/depth"]):
        got = probe.wait_for(n, timeout=15)
    assert len(got) == n
    _as_run_of([m.depth for m in got], live)
    assert got[-1].pub_time - got[0].pub_time < (n - 1) / 30 / 2


def test_loop_plays_again_from_the_start(recording):
    path, _ = recording
    n = oni_file.inspect(path).streams[1].frames
    with TopicProbe("/depth", msg.DepthImage) as probe, \
            spin_node(SensorOpenNI2Node, uri=str(path), skeleton="off", rate=0.0, loop=True, wait_for=["/depth"]):
        got = probe.wait_for(n + 10, timeout=20)
    assert np.array_equal(got[n].depth, got[0].depth)
    assert all(b.stamp > a.stamp for a, b in zip(got, got[1:]))


def test_oni_to_bag_writes_every_frame(recording, tmp_path):
    path, live = recording
    n = oni_file.inspect(path).streams[1].frames
    summary = oni_to_bag(path, tmp_path / "take.mcap", start=1_700_000_000.0, progress=False)
    assert summary["frames"] == {"depth": n} and summary["missing"] == {}
    got = [m.decode() for m in BagReader(tmp_path / "take.mcap").messages()]
    assert [type(m) for m in got] == [msg.DepthImage] * n
    _as_run_of([m.depth for m in got], live)
    assert got[0].stamp == pytest.approx(1_700_000_000.0)
    assert np.diff([m.stamp for m in got]) == pytest.approx(np.full(n - 1, 1 / 30), abs=1e-3)
    assert got[0].fx == pytest.approx(575.816 / 2, abs=0.01)


def test_cli_records_inspects_and_converts_with_colour(tmp_path):
    oni, bag = tmp_path / "take.oni", tmp_path / "take.mcap"
    with spawn(["depthpuppet", "oni", "record", "--uri", "dummy", "-n", "20", "--color", "-o", str(oni),
                "--no-progress"]) as p:
        assert p.wait(30) == 0, p.output
    with spawn(["depthpuppet", "oni", "info", str(oni), "--json"]) as p:
        assert p.wait(30) == 0, p.output
        info = json.loads(p.output[p.output.index("{"):])
    kinds = {s["kind"]: s for s in info["streams"]}
    assert set(kinds) == {"depth", "color"} and info["playable"] and info["complete"]
    assert kinds["depth"]["mode"] == "320x240@30" and kinds["depth"]["frames"] >= 18
    with spawn(["depthpuppet", "oni", "convert", str(oni), "-o", str(bag), "--no-progress"]) as p:
        assert p.wait(30) == 0, p.output
    counts = {}
    for m in BagReader(bag).messages():
        counts[m.topic] = counts.get(m.topic, 0) + 1
    assert counts == {"/depth": kinds["depth"]["frames"], "/color": kinds["color"]["frames"]}


def test_record_oni_repairs_its_output(tmp_path):
    s = record_oni("dummy", tmp_path / "r.oni", 10, progress=False)
    assert s["repaired"] == ["Depth"] and oni_file.inspect(tmp_path / "r.oni").playable

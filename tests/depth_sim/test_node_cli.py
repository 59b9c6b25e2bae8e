"""The depth_sim node and ``bag render`` as real processes: topics and types on real sockets,
the rendered bag through ``bag info`` and the replay node, one-line errors for bad parameters."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

import messages as msg
from nodes.runtime.testing import TopicProbe, spawn


@pytest.fixture(scope="module")
def walk():
    from tests.conftest import SHARED_DATA
    path = SHARED_DATA / "mocap" / "cmu" / "08_09.bvh"
    if not path.exists():
        pytest.skip("real datasets not found")
    return path


def run_cli(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "nodes.cli", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout)


def test_node_publishes_depth_labels_truth_and_floor(walk):
    with TopicProbe("/depth", msg.DepthImage) as depth, TopicProbe("/skeleton/truth", msg.Skeleton) as truth, \
         TopicProbe("/depth/labels", msg.LabelImage) as labels, TopicProbe("/floor", msg.FloorPlane) as floor:
        with spawn(["depthpuppet", "run", "depth_sim", "-p", f"clip={walk}", "-p", "body=rigs/riggedfigure/rig.yaml",
                    "-p", "loop=false", "-p", "camera_height=1.2", "-p", "camera_pitch=8"]) as node:
            got = depth.wait_for(20, timeout=90)
            truth.wait_for(20, timeout=30)
            labels.wait_for(20, timeout=30)
            fl = floor.wait_for(1, timeout=30)[0]
            assert node.wait(120) == 0, node.output            # the clip ends: the node exits cleanly
    d = got[-1]
    assert d.depth.shape == (240, 320) and d.fx == pytest.approx(286) and (d.depth > 0).mean() > 0.5
    assert fl.source == "sim" and fl.offset == pytest.approx(1.2)
    assert np.degrees(np.arccos(fl.normal[1])) == pytest.approx(8.0, abs=1e-3)
    lab = labels.received[-1]
    assert lab.labels.shape == (240, 320) and lab.legend[:3] == ["none", "floor", "wall"] and "l_hand" in lab.legend
    stamps = {m.stamp for m in depth.received} & {m.stamp for m in truth.received}
    assert len(stamps) >= 15                                   # depth and truth of one frame share the stamp
    assert "end of clip" in node.output


def test_bag_render_then_info_and_replay(walk, tmp_path):
    out = tmp_path / "walk.mcap"
    r = run_cli("bag", "render", walk, "-o", out, "--body", "rigs/riggedfigure/rig.yaml", "--frames", "12",
                "--seed", "9", "--no-progress")
    assert r.returncode == 0, r.stderr
    assert "12 frames of riggedfigure" in r.stdout
    info = json.loads(run_cli("bag", "info", out, "--json").stdout)
    assert info["closed"] and info["topics"]["/depth"]["count"] == 12
    assert info["topics"]["/depth"]["type"] == "DepthImage" and info["topics"]["/depth/labels"]["type"] == "LabelImage"
    assert info["topics"]["/floor"]["latched"] and info["topics"]["/skeleton/truth"]["count"] == 12
    assert info["metadata"]["depthpuppet.render"]["seed"] == "9"
    with TopicProbe("/depth", msg.DepthImage) as depth, TopicProbe("/floor", msg.FloorPlane) as floor:
        with spawn(["depthpuppet", "bag", "play", str(out), "--wait-for", "/depth", "--no-progress"]) as play:
            assert play.wait(60) == 0, play.output
        got = depth.wait_for(12, timeout=30)
        assert floor.wait_for(1, timeout=10)[0].source == "sim"
    assert [m.depth.shape for m in got] == [(240, 320)] * 12
    # the same seed renders the same bag
    again = tmp_path / "again.mcap"
    assert run_cli("bag", "render", walk, "-o", again, "--body", "rigs/riggedfigure/rig.yaml", "--frames", "12",
                   "--seed", "9", "--no-progress").returncode == 0
    from nodes.bag.bagfile import BagReader
    first = [m.decode().depth for m in BagReader(out).messages(["/depth"])]
    second = [m.decode().depth for m in BagReader(again).messages(["/depth"])]
    assert all(np.array_equal(a, b) for a, b in zip(first, second))


@pytest.mark.parametrize("args, expected", [
    (["run", "depth_sim", "-p", "clip=missing.bvh"], "missing.bvh: clip not found"),
    (["run", "depth_sim", "-p", "clip={walk}", "-p", "resolution=800x600"], "resolution"),
    (["run", "depth_sim", "-p", "clip={walk}", "-p", "body=rigs/humanoid/rig.yaml"], "field 'mesh'"),
    (["run", "depth_sim", "-p", "clip={walk}", "-p", "camera_height=9"], "camera_height"),
    (["bag", "render", "missing.bvh", "-o", "{tmp}/x.mcap"], "missing.bvh: clip not found"),
    (["bag", "render", "{walk}", "-o", "{tmp}/x.mcap", "--rate", "0"], "--rate"),
])
def test_bad_parameters_are_one_line_errors(walk, tmp_path, args, expected):
    r = run_cli(*[a.format(walk=walk, tmp=tmp_path) for a in args], timeout=120)
    assert r.returncode != 0
    lines = [ln for ln in r.stderr.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 and expected in lines[0], r.stderr


def test_sim_drives_the_retarget_without_a_camera(walk):
    """depth_sim's truth in place of a tracker's /skeleton: the graph downstream runs on it."""
    with TopicProbe("/pose/raw", msg.Pose) as poses:
        with spawn(["depthpuppet", "run", "retarget", "-p", "rig=rigs/makehuman/rig.yaml"]), \
             spawn(["depthpuppet", "run", "depth_sim", "-p", f"clip={walk}", "-p", "body=rigs/riggedfigure/rig.yaml",
                    "-r", "/skeleton/truth:=/skeleton"]) as sim:
            got = poses.wait_for(20, timeout=120)
            assert sim.popen.poll() is None, sim.output
    assert all(p.rig == "makehuman" and not (p.flags & msg.FLAG_INVALID_INPUT) for p in got)
    assert len({p.stamp for p in got}) == len(got)

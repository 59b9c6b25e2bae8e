"""The export node for real: attached to the running demo graph (``depthpuppet launch`` of a file
that includes ``launch/demo.yaml`` and ``launch/export.yaml``), stopped with Ctrl-C mid-take; and
run alone (``depthpuppet run export``), fed poses, then SIGKILLed.

* every /pose that reached the exporter is a frame of the BVH Blender imports (counted), in
  order, each equal to the graph's /pose (probed alongside) through forward kinematics (≤ 1 mm);
* the GLB's mesh at frame k, deformed by Blender, is the skin node's /mesh at frame k (≤ 1 mm);
* after SIGKILL the BVH holds every frame written and the GLB its last checkpoint;
* malformed poses and another rig's poses are counted and dropped; the node keeps running.
"""

from __future__ import annotations

import re
import signal
import time

import numpy as np
import pygltflib
import pytest

import messages as msg
from nodes.bag.bagfile import BagReader
from nodes.bag.bvh import bvh_local_rotations, read_bvh
from nodes.rig import load_rig
from nodes.rig.forward_kinematics import global_rotations_positions, quaternions_to_matrices
from nodes.runtime.testing import TopicProbe, TopicPublisher, spawn, wait_until
from tests.export.test_bvh_writer import angle_deg, random_poses

pytestmark = [pytest.mark.slow, pytest.mark.timeout(900)]
MM = 1e-3
SUMMARY = re.compile(r"wrote (?P<files>.+?): (?P<frames>\d+) frames.*?received (?P<received>\d+) /pose, "
                     r"(?P<missed>\d+) missed \(sequence gaps\), (?P<dropped>\d+) dropped")


def bvh_frames_on_disk(path) -> int:
    """The frame count in the header of a BVH being written (0 while absent)."""
    try:
        text = path.read_text()
    except OSError:
        return 0
    m = re.search(r"^Frames:\s*(\d+)", text, re.M)
    return int(m.group(1)) if m else 0


@pytest.fixture(scope="module")
def live(tmp_path_factory, repo_root):
    import os

    tmp = tmp_path_factory.mktemp("live")
    graph = tmp / "graph"
    graph.mkdir()
    old = os.environ.get("DEPTHPUPPET_GRAPH_DIR")
    os.environ["DEPTHPUPPET_GRAPH_DIR"] = str(graph)
    bvh, glb = tmp / "live.bvh", tmp / "live.glb"
    launch_file = tmp / "demo_export.yaml"
    launch_file.write_text(
        "include:\n"
        f"  - {{file: {repo_root / 'launch' / 'demo.yaml'}, args: {{skinning: lbs, headless: 'true', frames: 'false', "
        f"out: {tmp / 'frames'}, width: 160, height: 120}}}}\n"
        f"  - {{file: {repo_root / 'launch' / 'export.yaml'}, args: {{bvh: {bvh}, gltf: {glb}}}}}\n")
    try:
        with TopicProbe("/pose", msg.Pose) as poses, TopicProbe("/mesh", msg.MeshVertices) as meshes:
            with spawn(["depthpuppet", "launch", str(launch_file)]) as launch:
                # Ctrl-C mid-take: the 8.3 s take is still playing
                wait_until(lambda: bvh_frames_on_disk(bvh) >= 90 or launch.popen.poll() is not None, 120,
                           message="90 frames exported")
                assert launch.popen.poll() is None, launch.output[-3000:]
                at_sigint = bvh_frames_on_disk(bvh)
                launch.popen.send_signal(signal.SIGINT)
                code = launch.wait(timeout=60)
                log = launch.output
            time.sleep(0.2)     # the probes' last messages (they were only ever faster than the exporter)
            return dict(code=code, log=log, bvh=bvh, glb=glb, poses=poses.received, meshes=meshes.received,
                        at_sigint=at_sigint, rig=load_rig(repo_root / "rigs" / "makehuman" / "rig.yaml"))
    finally:
        if old is None:
            os.environ.pop("DEPTHPUPPET_GRAPH_DIR", None)
        else:
            os.environ["DEPTHPUPPET_GRAPH_DIR"] = old


def summary(log: str) -> dict:
    m = SUMMARY.search(log)
    if not m:
        print(log)
    assert m, "no summary line from the exporter (log printed above)"
    print("exporter:", log[m.start():].splitlines()[0])
    held = re.search(r"(\d+) gap frames held", m.group(0))
    return dict(frames=int(m.group("frames")), received=int(m.group("received")), missed=int(m.group("missed")),
                dropped=int(m.group("dropped")), held=int(held.group(1)) if held else 0)


def aligned(frames_joints: np.ndarray, poses: list, rig) -> int:
    """Index of the probed pose that BVH frame 0 is (the exporter may have joined a little later
    or earlier than the probe); asserts the whole run then matches pose for pose."""
    q = np.array([p.rotations for p in poses])
    tr = np.array([p.root_translation for p in poses])
    _, joints = global_rotations_positions(rig.parents, rig.rest_positions, q, tr)
    n = len(frames_joints)
    for s in range(len(poses) - n + 1):
        if np.abs(joints[s] - frames_joints[0]).max() < 1 * MM and \
                np.abs(joints[s:s + n] - frames_joints).max() < 1 * MM:
            return s
    raise AssertionError("the exported frames are not a run of consecutive /pose messages")


def test_ctrl_c_finalises_and_blender_imports_every_frame_that_reached_the_exporter(live, blender_import):
    s = summary(live["log"])
    print(f"live export: {s}, {live['at_sigint']} frames on disk at SIGINT, probe saw {len(live['poses'])} /pose")
    assert s["dropped"] == 0 and s["missed"] == 0
    assert s["frames"] == s["received"] >= live["at_sigint"] >= 90
    take_frames = sum(1 for _ in BagReader("launch/demo_take.mcap").messages(["/skeleton"]))
    assert s["frames"] < take_frames - 30      # stopped mid-take, a second or more before its end
    doc = blender_import("bvh", live["bvh"])
    assert len(doc["keyframes"]) == s["frames"] + s["held"]
    rig = live["rig"]
    idx = [doc["bones"].index(n) for n in rig.joint_names]
    assert s["held"] == 0      # a 30 Hz graph on loopback: no stamp gaps to fill
    start = aligned(doc["heads"][:, idx], live["poses"], rig)
    print(f"BVH frames = /pose {start}..{start + s['frames'] - 1} of the probe")
    # the project's own reader agrees, rotation by rotation
    clip = read_bvh(live["bvh"], unit_m=1.0)
    assert clip.n_frames == s["frames"] and clip.frame_time == pytest.approx(1 / 30, rel=0.02)
    q = np.array([p.rotations for p in live["poses"][start:start + s["frames"]]])
    assert angle_deg(quaternions_to_matrices(q), bvh_local_rotations(clip)[:, [clip.index(n) for n in rig.joint_names]]).max() <= 0.01


def test_glb_mesh_in_blender_is_the_skin_nodes_mesh(live, blender_import):
    s = summary(live["log"])
    rig = live["rig"]
    T = s["frames"]
    frames = sorted({0, T // 2, T - 1})
    doc = blender_import("gltf", live["glb"], mesh_frames=frames)
    assert len(doc["keyframes"]) == T
    idx = [doc["bones"].index(n) for n in rig.joint_names]
    start = aligned(doc["heads"][:, idx], live["poses"], rig)
    stamps = np.array([p.stamp for p in live["poses"][start:start + T]])
    t = (doc["keyframes"] - doc["keyframes"][0]) / doc["fps"]
    assert np.abs(t - (stamps - stamps[0])).max() < 1e-3        # the graph's own timing
    mesh_by_stamp = {m.stamp: m.vertices for m in live["meshes"]}
    compared = 0
    for k in frames:
        ref = mesh_by_stamp.get(stamps[k])
        if ref is None:          # the probe's "reliable" queue keeps them all; a miss would show here
            continue
        e = np.linalg.norm(doc["mesh"][k] - ref, axis=1)
        print(f"live GLB frame {k}: Blender's mesh vs the skin node's /mesh: median {np.median(e) / MM:.4f} mm, "
              f"max {e.max() / MM:.4f} mm")
        assert e.max() < 1 * MM
        compared += 1
    assert compared == len(frames)


def test_node_refuses_an_unwritable_output_with_one_line(tmp_path):
    with spawn(["depthpuppet", "run", "export", "-p", "bvh=/proc/live.bvh", "-p", "gltf="]) as node:
        code = node.wait(timeout=120)
    lines = [ln for ln in node.output.splitlines() if ln.strip()]
    assert code == 2 and len(lines) == 1 and "/proc/live.bvh" in lines[0] and "cannot write" in lines[0], node.output
    with spawn(["depthpuppet", "run", "export", "-p", "bvh=", "-p", "gltf="]) as node:
        assert node.wait(timeout=120) == 2 and "at least one output" in node.output, node.output


def test_export_include_is_a_valid_launch_file(tmp_path, repo_root):
    wrapper = tmp_path / "w.yaml"
    wrapper.write_text(f"include:\n  - {repo_root / 'launch' / 'demo.yaml'}\n"
                       f"  - {{file: {repo_root / 'launch' / 'export.yaml'}, args: {{bvh: {tmp_path / 'a.bvh'}}}}}\n")
    with spawn(["depthpuppet", "launch", str(wrapper), "--check"]) as check:
        assert check.wait(timeout=60) == 0, check.output
    exporter = next(ln for ln in check.output.splitlines() if ln.startswith("exporter: export"))
    assert str(tmp_path / "a.bvh") in exporter and "rigs/makehuman/rig.yaml" in exporter, exporter


def test_offline_chain_makes_the_graphs_poses(live):
    """`depthpuppet export` of a /skeleton bag runs the same filter and retarget code with the demo
    graph's settings: its poses are the running graph's /pose, frame for frame."""
    from nodes.export.cli import chain_settings
    from nodes.export.take import read_take

    rig = live["rig"]
    stages, _ = chain_settings("launch/demo.yaml", [])
    take = read_take("launch/demo_take.mcap", rig, clean=stages["clean"], retarget=stages["retarget"],
                     filter=stages["filter"])
    graph = np.array([p.rotations for p in live["poses"]])
    graph_tr = np.array([p.root_translation for p in live["poses"]])
    n = len(graph)
    err = angle_deg(quaternions_to_matrices(take.rotations[:n]), quaternions_to_matrices(graph))
    print(f"offline chain vs the graph's /pose over {n} frames: max {err.max():.2e}°, root "
          f"{np.abs(take.root_translations[:n] - graph_tr).max():.2e} m")
    assert err.max() < 0.01 and np.abs(take.root_translations[:n] - graph_tr).max() < 1e-5


def test_sigkill_keeps_the_bvh_frames_and_the_last_glb_checkpoint(tmp_path):
    rig = load_rig("rigs/makehuman/rig.yaml")
    bvh, glb = tmp_path / "k.bvh", tmp_path / "k.glb"
    q, tr = random_poses(rig, 30, seed=11, spread=1.0)
    with TopicPublisher("/pose", msg.Pose) as pub, \
            spawn(["depthpuppet", "run", "export", "-p", f"bvh={bvh}", "-p", f"gltf={glb}", "-p", "checkpoint=0.3",
                   "-p", "rate=30"]) as node:
        pub.wait_for_subscribers(1, timeout=120)
        # another rig's pose and a malformed one: counted, dropped, the node goes on
        pub.publish(msg.Pose(rig="other", rotations=np.tile(np.float32([1, 0, 0, 0]), (5, 1)),
                             root_translation=np.zeros(3, np.float32), joint_flags=np.zeros(5, np.uint8), stamp=1.0))
        with TopicPublisher("/rig", msg.Rig, latched=True) as rig_pub:
            rig_pub.publish(load_rig("rigs/riggedfigure/rig.yaml").to_message())
            node.wait_for_output("the graph's /rig is 'riggedfigure'", timeout=30)
        bad = np.tile(np.float32([1, 0, 0, 0]), (rig.n_joints, 1))
        bad[3] = [np.nan, 0, 0, 0]
        pub.publish(msg.Pose(rig=rig.name, rotations=bad, root_translation=np.zeros(3, np.float32),
                             joint_flags=np.zeros(rig.n_joints, np.uint8), stamp=1.01))
        for t in range(30):
            pub.publish(msg.Pose(rig=rig.name, rotations=q[t].astype(np.float32), root_translation=tr[t].astype(np.float32),
                                 joint_flags=np.zeros(rig.n_joints, np.uint8), stamp=2.0 + t / 30))
        wait_until(lambda: bvh_frames_on_disk(bvh) == 30, 60, message="30 BVH frames on disk")

        def glb_frames() -> int:
            try:
                doc = pygltflib.GLTF2().load(str(glb))
                return doc.accessors[doc.animations[0].samplers[0].input].count
            except Exception:
                return 0
        wait_until(lambda: glb_frames() == 30, 60, message="a GLB checkpoint with 30 frames")
        assert "dropped 1 /pose message(s) (wrong_rig)" in node.output and "(invalid)" in node.output, node.output
        node.popen.kill()        # SIGKILL: no teardown
        node.popen.wait(10)
    clip = read_bvh(bvh, unit_m=1.0)
    assert clip.n_frames == 30
    idx = [clip.index(n) for n in rig.joint_names]
    assert angle_deg(quaternions_to_matrices(q), bvh_local_rotations(clip)[:, idx]).max() <= 0.01
    assert glb_frames() == 30

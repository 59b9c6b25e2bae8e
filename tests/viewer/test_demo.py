"""The README's main command, for real: ``depthpuppet launch launch/demo.yaml`` headless (replay →
retarget → filter → skin → viewer, five processes), with ``bag record`` and ``topic hz /mesh``
attached, and the rendered frames checked against the retargeted rig projected into them."""

from __future__ import annotations

import re
import signal

import numpy as np
import pytest
from PIL import Image
from scipy.ndimage import distance_transform_edt

import messages as msg
from nodes.bag.bagfile import BagReader
from nodes.bag.info import bag_info
from nodes.rig.forward_kinematics import global_rotations_positions
from nodes.runtime.discovery import Directory
from nodes.runtime.testing import TopicProbe, spawn, wait_until
from tests.viewer.helpers import character_mask, project, read_index

pytestmark = [pytest.mark.slow, pytest.mark.timeout(240)]

W, H = 320, 240
RATE = 30.0


@pytest.fixture(scope="module")
def demo(tmp_path_factory, repo_root):
    """Run the demo once; return what it left: frames, index, poses, rig, bag, hz output, log."""
    import os

    tmp = tmp_path_factory.mktemp("demo")
    # module scope: the per-test isolated graph directory is not set up yet, make our own
    graph = tmp / "graph"
    graph.mkdir()
    old = os.environ.get("DEPTHPUPPET_GRAPH_DIR")
    os.environ["DEPTHPUPPET_GRAPH_DIR"] = str(graph)
    out, bag = tmp / "frames", tmp / "attached.mcap"
    try:
        with TopicProbe("/pose", msg.Pose) as poses, TopicProbe("/rig", msg.Rig) as rig, \
                TopicProbe("/diagnostics", msg.Diagnostics) as diagnostics, \
                spawn(["depthpuppet", "bag", "record", "-o", str(bag), "/mesh", "/skeleton"]) as recorder, \
                spawn(["depthpuppet", "topic", "hz", "/mesh"]) as hz:
            def attached() -> bool:
                types = {r.node_type for r in Directory().records()}
                return {"record", "hz"} <= types or recorder.popen.poll() is not None
            wait_until(attached, 30, message="recorder and hz attached")
            with spawn(["depthpuppet", "launch", str(repo_root / "launch" / "demo.yaml"), f"out:={out}",
                        "headless:=true", f"width:={W}", f"height:={H}"]) as launch:
                code = launch.wait(timeout=200)
                log = launch.output
            hz_lines = hz.output
            recorder.popen.send_signal(signal.SIGINT)
            assert recorder.wait(timeout=20) == 0, recorder.output
            last_diagnostics = {d.node: d.stats for d in diagnostics.received}
            return dict(code=code, log=log, out=out, index=read_index(out), poses=poses.received,
                        diagnostics=last_diagnostics,
                        rig=rig.received[-1], bag=bag_info(bag), bag_path=bag, hz=hz_lines)
    finally:
        if old is None:
            os.environ.pop("DEPTHPUPPET_GRAPH_DIR", None)
        else:
            os.environ["DEPTHPUPPET_GRAPH_DIR"] = old


def frame_and_joints(demo, record) -> tuple[np.ndarray, np.ndarray | None]:
    """The rendered frame's character mask and, if its pose was seen, the rig's joints in pixels."""
    mask = character_mask(np.asarray(Image.open(demo["out"] / record["file"])))
    pose = next((p for p in demo["poses"] if p.stamp == record["stamp"]), None)
    if pose is None:
        return mask, None
    rig = demo["rig"]
    _, joints = global_rotations_positions(rig.parents, rig.rest_positions, pose.rotations, pose.root_translation)
    return mask, project(joints, record["view"], record["projection"], W, H)


def test_demo_runs_to_the_end_and_says_where_the_frames_are(demo):
    assert demo["code"] == 0, demo["log"][-3000:]
    assert f"wrote {len(demo['index'])} frames to {demo['out']}" in demo["log"]
    assert (demo["out"] / "viewer.gif").stat().st_size > 10_000
    # the take is 8.3 s: even with the renderer yielding the CPU to the pipeline (a few renders a
    # second on a busy 2-core machine) there are ten frames or more
    assert len(demo["index"]) >= 10


def test_character_is_in_view_in_every_frame(demo):
    fractions = [character_mask(np.asarray(Image.open(demo["out"] / r["file"]))).mean() for r in demo["index"]]
    # the body at 320x240 covers ~3 % of the frame standing (tests/viewer/test_scene.py)
    empty = [(r["file"], round(f, 4)) for r, f in zip(demo["index"], fractions) if f <= 0.01]
    assert not empty, empty


def test_silhouette_matches_the_projected_rig(demo):
    inside, height_ratio, matched = [], [], 0
    for record in demo["index"]:
        mask, px = frame_and_joints(demo, record)
        if px is None:
            continue
        matched += 1
        # every joint of the rig lies on the character (joints are inside the body: allow 3 px)
        dist = distance_transform_edt(~mask)
        ix = np.clip(px.round().astype(int), [0, 0], [W - 1, H - 1])
        inside.append(dist[ix[:, 1], ix[:, 0]] <= 3)
        ys = np.nonzero(mask.any(axis=1))[0]
        # the silhouette spans the joints' height plus the head above the head joint and the feet
        height_ratio.append((ys.max() - ys.min()) / max(px[:, 1].max() - px[:, 1].min(), 1))
    assert matched >= 0.9 * len(demo["index"]), (matched, len(demo["index"]))
    inside = np.array(inside)
    print(f"rig joints on the silhouette: {inside.mean():.3f} of {inside.size}; silhouette/joints height "
          f"p5/median/p95 {np.percentile(height_ratio, [5, 50, 95]).round(3)}")
    assert inside.mean() > 0.95, inside.mean(0)
    assert 1.0 < np.median(height_ratio) < 1.5 and np.percentile(height_ratio, 5) > 0.9, np.percentile(height_ratio, [5, 50, 95])


def test_frames_change_where_the_clip_moves(demo):
    records = [r for r in demo["index"] if frame_and_joints(demo, r)[1] is not None]
    step = max(1, len(records) // 25)
    changed_near_joints, change, motion = [], [], []
    for a, b in zip(records[::step], records[step::step]):
        (ma, pa), (mb, pb) = frame_and_joints(demo, a), frame_and_joints(demo, b)
        diff = ma ^ mb
        # where the joints moved in the picture (relative to the pelvis, as the camera follows)
        moved = np.linalg.norm((pb - pb[0]) - (pa - pa[0]), axis=1)
        change.append(diff.sum() / max(ma.sum(), 1))
        motion.append(moved.mean())
        shifted = np.linalg.norm(pb - pa, axis=1) > 3  # joints that moved in the picture
        if diff.sum() > 50 and shifted.any():
            # the changed pixels lie along the bones of the joints that moved (in either frame)
            parents = demo["rig"].parents
            bones = [(j, int(parents[j])) for j in range(len(parents)) if parents[j] >= 0
                     and (shifted[j] or shifted[parents[j]])]
            near = np.zeros((H, W), bool)
            for q in (pa, pb):
                for child, parent in bones:
                    points = q[parent] + np.linspace(0, 1, 12)[:, None] * (q[child] - q[parent])
                    x, y = np.round(points).astype(int).T
                    ok = (x >= 0) & (x < W) & (y >= 0) & (y < H)
                    near[y[ok], x[ok]] = True
            dist = distance_transform_edt(~near)
            # within a limb's thickness (~12 px at this size) of a moving bone
            changed_near_joints.append((dist[diff] < 12).mean())
    change, motion = np.array(change), np.array(motion)
    print(f"{len(change)} frame pairs: silhouette change median {np.median(change):.3f} of its area; "
          f"correlation with joint motion {np.corrcoef(change, motion)[0, 1]:.2f}; "
          f"changed pixels near moving bones median {np.median(changed_near_joints):.3f}")
    assert (change > 0.1).mean() > 0.5, change           # the character moves through the take
    assert np.corrcoef(change, motion)[0, 1] > 0.3, (change, motion)  # more joint motion, more change
    assert np.median(changed_near_joints) > 0.8, changed_near_joints


def test_record_and_hz_attached_the_demo_keeps_its_rate(demo):
    mesh = demo["bag"].topics["/mesh"]
    skeleton = demo["bag"].topics["/skeleton"]
    # the recorder lost nothing, and the mesh stream ran at the sensor's rate start to end
    assert mesh.gaps == 0 and skeleton.gaps == 0
    assert skeleton.count == 249 and mesh.count >= 240, (skeleton.count, mesh.count)
    # (the span's ends are not the rate: the filter releases its last lagged frames after a pause)
    times = np.array([m.log_time for m in BagReader(demo["bag_path"]).messages({"/mesh"})])
    bag_rate = 1.0 / np.median(np.diff(times))
    assert abs(bag_rate - RATE) < 1.5, bag_rate
    # the viewer received the stream too: every mesh reached it; on a loaded machine its "latest"
    # subscription skips the ones superseded before its loop got to them (counted, not lost)
    receipts = np.loadtxt(demo["out"] / "receipts.csv", delimiter=",", skiprows=1)
    seen = demo["diagnostics"]["viewer"]["subscribed"]["/mesh"]
    # exact but for the ends: the first mesh can go out before the viewer's subscription is
    # connected (not a gap: no earlier sequence number), and its last /diagnostics report may
    # precede the take's final frame
    accounted = seen["count"] + seen.get("missed", 0)
    assert mesh.count - 2 <= accounted <= mesh.count, (seen, mesh.count)
    assert len(receipts) == seen["count"] - seen.get("skipped", 0), (len(receipts), seen)
    assert len(receipts) >= 0.5 * mesh.count, (len(receipts), mesh.count)
    # what it drew came at the sensor's pace: stamps 1/30 s apart for consecutive frames
    steps = np.diff(receipts[:, 0]) / np.maximum(np.diff(receipts[:, 1]), 1)
    assert abs(1.0 / np.median(steps) - RATE) < 3.0
    # and topic hz saw ~30 Hz while attached
    rates = [float(x) for x in re.findall(r"average rate: ([\d.]+) Hz", demo["hz"])]
    print(f"bag: /mesh {mesh.count} msgs at {bag_rate:.2f} Hz, gaps {mesh.gaps}; viewer received "
          f"{len(receipts)} at {1.0 / np.median(np.diff(receipts[:, 2])):.2f} Hz; topic hz median {np.median(rates):.2f} Hz")
    assert rates and abs(np.median(rates) - RATE) < 1.5, demo["hz"][-500:]

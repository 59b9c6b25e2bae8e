"""``depthpuppet export`` as a user runs it (real processes, real bags): a mocap clip imported with
``bag import bvh`` comes back through the project's own BVH reader as the same motion (≤ 0.01°);
a /pose bag is exported as recorded; mistakes get one line and a non-zero exit."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import messages as msg
from nodes.bag.bagfile import BagReader, BagWriter
from nodes.bag.bvh import bvh_forward_kinematics, bvh_local_rotations, read_bvh
from nodes.export.cli import chain_settings
from nodes.export.take import read_take
from nodes.rig import load_rig
from nodes.rig.forward_kinematics import global_rotations_positions, quaternions_to_matrices
from tests.export.test_bvh_writer import angle_deg, random_poses

pytestmark = pytest.mark.timeout(600)


def depthpuppet(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "nodes.cli", *args], capture_output=True, text=True, timeout=500)


@pytest.fixture(scope="module")
def rig():
    return load_rig("rigs/makehuman/rig.yaml")


@pytest.fixture(scope="module")
def pose_bag(tmp_path_factory, rig):
    """A bag of /pose (what `bag record` writes in a running graph), 40 frames at 30 Hz with a
    2-frame gap, plus the poses themselves."""
    q, tr = random_poses(rig, 40, seed=7, spread=1.0)
    stamps = 5000.0 + np.r_[np.arange(20), np.arange(22, 42)] / 30.0
    path = tmp_path_factory.mktemp("bags") / "poses.mcap"
    with BagWriter(path) as w:
        w.add("/rig", rig.to_message(), stamps[0])
        for t in range(40):
            w.add("/pose", msg.Pose(rig=rig.name, rotations=q[t].astype(np.float32),
                                    root_translation=tr[t].astype(np.float32),
                                    joint_flags=np.zeros(rig.n_joints, np.uint8), stamp=stamps[t]))
    return path, q.astype(np.float32), tr.astype(np.float32), stamps


@pytest.mark.parametrize("clip_name", ["cmu/08_09.bvh", "cmu/131_03.bvh", "cmu_ccrig/005_06.bvh"])
def test_mocap_clip_round_trips_through_the_projects_bvh_reader(shared_data, tmp_path, rig, clip_name):
    # a walk (standard CMU names), start-hop-stop (ASF names), a cartwheel (CC rig, cm, 60 fps: the
    # head below the hips, ≈4 full turns — Euler angles through every wrap and near gimbal lock)
    clip = shared_data / "mocap" / clip_name
    take_bag, out = tmp_path / "walk.mcap", tmp_path / "walk.bvh"
    r = depthpuppet("bag", "import", "bvh", str(clip), "-o", str(take_bag))
    assert r.returncode == 0, r.stderr
    r = depthpuppet("export", str(take_bag), "--bvh", str(out), "--no-progress")
    assert r.returncode == 0, r.stderr
    assert "from /skeleton" in r.stdout, r.stdout

    # the motion the graph's chain makes of the clip (the same filter and retarget classes)
    stages, _ = chain_settings("launch/demo.yaml", [])
    take = read_take(take_bag, rig, clean=stages["clean"], retarget=stages["retarget"], filter=stages["filter"])
    n_skeletons = sum(1 for _ in BagReader(take_bag).messages(["/skeleton"]))
    assert take.n_frames == n_skeletons          # every frame of the take, the lag's last ones too

    back = read_bvh(out, unit_m=1.0)
    assert back.n_frames == take.n_frames
    assert back.frame_time == pytest.approx(np.median(np.diff(take.stamps)), rel=1e-6)
    idx = [back.index(n) for n in rig.joint_names]
    err = angle_deg(quaternions_to_matrices(take.rotations), bvh_local_rotations(back)[:, idx])
    print(f"{clip.name}: {back.n_frames} frames, max rotation error {err.max():.2e}° (per joint max "
          f"{np.round(err.max(axis=0), 6).tolist()})")
    assert err.max() <= 0.01
    _, pos = bvh_forward_kinematics(back)
    _, ours = global_rotations_positions(rig.parents, rig.rest_positions, take.rotations, take.root_translations)
    assert np.abs(pos[:, idx] - ours).max() < 1e-5
    # the performer moves: the root travels
    assert np.linalg.norm(pos[:, idx[rig.root]] - pos[0, idx[rig.root]], axis=1).max() > 0.3


def test_pose_bag_is_exported_as_recorded_with_gaps_held(pose_bag, tmp_path, rig):
    path, q, tr, stamps = pose_bag
    out_bvh, out_glb = tmp_path / "p.bvh", tmp_path / "p.glb"
    r = depthpuppet("export", str(path), "--bvh", str(out_bvh), "--gltf", str(out_glb), "--units", "cm",
                    "--no-progress")
    assert r.returncode == 0, r.stderr
    assert "40 frames" in r.stdout and "2 gap frames held" in r.stdout, r.stdout
    back = read_bvh(out_bvh, unit_m=0.01)
    assert back.n_frames == 42 and back.frame_time == pytest.approx(1 / 30, rel=1e-6)
    idx = [back.index(n) for n in rig.joint_names]
    local = bvh_local_rotations(back)[:, idx]
    expected = np.concatenate([q[:20], q[19:20], q[19:20], q[20:]])      # the last pose held over the gap
    assert angle_deg(quaternions_to_matrices(expected), local).max() <= 0.01
    assert out_glb.stat().st_size > 100_000


def test_skeleton_settings_can_be_overridden_and_are_checked(tmp_path):
    stages, rig_path = chain_settings("launch/demo.yaml", ["clean.lag=2", "retarget.method=paper"])
    assert stages["clean"].lag == 2 and stages["retarget"].method == "paper"
    assert stages["filter"] is None  # the demo graph has no /pose filter after retarget
    assert rig_path.endswith("rigs/makehuman/rig.yaml")
    r = depthpuppet("export", "launch/demo_take.mcap", "--bvh", str(tmp_path / "x.bvh"), "--set", "clean.lag=99")
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "lag" in r.stderr, r.stderr


def one_line_error(r: subprocess.CompletedProcess, *fragments: str) -> None:
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("depthpuppet: ") and "Traceback" not in r.stderr, r.stderr
    for f in fragments:
        assert f in lines[0], lines[0]


def test_bag_without_pose_or_skeleton(tmp_path):
    bag = tmp_path / "labels.mcap"
    with BagWriter(bag) as w:
        w.add("/skeleton/label", msg.FrameLabel(kind="ok", joints=np.zeros(0, np.int32), stamp=1.0))
    r = depthpuppet("export", str(bag), "--bvh", str(tmp_path / "x.bvh"))
    one_line_error(r, str(bag), "/pose or /skeleton", "/skeleton/label")
    assert not (tmp_path / "x.bvh").exists()


def test_from_skeleton_on_a_pose_bag_names_what_is_missing(pose_bag, tmp_path):
    r = depthpuppet("export", str(pose_bag[0]), "--bvh", str(tmp_path / "x.bvh"), "--from", "skeleton")
    one_line_error(r, "expected a /skeleton topic", "/pose")


def test_unwritable_output_paths(pose_bag, tmp_path):
    path = pose_bag[0]
    (tmp_path / "a_file").write_text("")
    one_line_error(depthpuppet("export", str(path), "--bvh", str(tmp_path / "nope" / "x.bvh")),
                   "nope/x.bvh", "does not exist")
    one_line_error(depthpuppet("export", str(path), "--gltf", str(tmp_path / "a_file" / "x.glb")), "a_file")
    one_line_error(depthpuppet("export", str(path), "--bvh", "/proc/take.bvh"), "/proc/take.bvh", "cannot write")
    one_line_error(depthpuppet("export", str(path), "--gltf", str(tmp_path)), "is a directory")
    one_line_error(depthpuppet("export", str(path)), "--bvh")


def test_rig_that_does_not_match_the_poses(pose_bag, tmp_path):
    r = depthpuppet("export", str(pose_bag[0]), "--bvh", str(tmp_path / "x.bvh"), "--rig", "rigs/riggedfigure/rig.yaml")
    one_line_error(r, "makehuman", "riggedfigure", "--rig")
    assert not (tmp_path / "x.bvh").exists()


def test_the_bags_rig_is_found_when_none_is_given(tmp_path):
    rig = load_rig("rigs/riggedfigure/rig.yaml")
    bag = tmp_path / "rf.mcap"
    q, tr = random_poses(rig, 5, seed=2, spread=0.5)
    with BagWriter(bag) as w:
        for t in range(5):
            w.add("/pose", msg.Pose(rig=rig.name, rotations=q[t].astype(np.float32),
                                    root_translation=tr[t].astype(np.float32),
                                    joint_flags=np.zeros(rig.n_joints, np.uint8), stamp=10 + t / 30))
    r = depthpuppet("export", str(bag), "--bvh", str(tmp_path / "rf.bvh"), "--no-progress")
    assert r.returncode == 0 and "rig riggedfigure" in r.stdout, r.stderr
    back = read_bvh(tmp_path / "rf.bvh", unit_m=1.0)
    idx = [back.index(n) for n in rig.joint_names]
    assert angle_deg(quaternions_to_matrices(q), bvh_local_rotations(back)[:, idx]).max() <= 0.01


def test_not_a_bag(tmp_path):
    bad = tmp_path / "take.mcap"
    bad.write_text("hello")
    one_line_error(depthpuppet("export", str(bad), "--bvh", str(tmp_path / "x.bvh")), "take.mcap", "MCAP")
    one_line_error(depthpuppet("export", str(tmp_path / "missing.mcap"), "--bvh", str(tmp_path / "x.bvh")),
                   "missing.mcap", "not found")

"""simulate_clip / Simulator / load_motion: clips from BVH and from bags (/pose, /skeleton),
placement in the room, reproducibility, both resolutions, bad input."""

from __future__ import annotations

import numpy as np
import pytest

import messages as msg
from messages.joint_sets import J
from nodes.bag.bagfile import BagWriter
from nodes.depth_sim import KinectV1, Simulator, simulate_clip
from nodes.depth_sim.motion import load_motion
from nodes.errors import UserError
from nodes.rig import load_rig


@pytest.fixture(scope="module")
def walk(request):
    from tests.conftest import SHARED_DATA
    path = SHARED_DATA / "mocap" / "cmu" / "08_09.bvh"
    if not path.exists():
        pytest.skip("real datasets not found")
    return path


def test_frames_of_a_clip(walk):
    frames = list(simulate_clip(walk, "rigs/riggedfigure/rig.yaml", seed=3))
    assert len(frames) == 74                                  # 294 frames at 120 fps, T-pose skipped, every 4th
    assert np.allclose(np.diff([f.stamp for f in frames]), 1 / 30)
    f = frames[10]
    assert f.depth.shape == (240, 320) and f.depth.dtype == np.uint16 and f.labels.dtype == np.uint8
    assert f.truth.shape == (15, 3)
    # truth in the camera frame: in front of the sensor, head above the feet; world feet on the floor
    assert (f.truth[:, 2] > 1.0).all() and f.truth[J["HEAD"], 1] > f.truth[J["L_FOOT"], 1] + 1.0
    feet = np.array([fr.truth_world[[J["L_FOOT"], J["R_FOOT"]], 1].min() for fr in frames])
    assert np.median(feet) == pytest.approx(0.08, abs=0.05)   # the ankle joint above the floor
    pelvis = np.mean([0.5 * (fr.truth_world[J["L_HIP"]] + fr.truth_world[J["R_HIP"]]) for fr in frames], axis=0)
    assert pelvis[0] == pytest.approx(0.0, abs=0.05) and pelvis[2] == pytest.approx(2.8, abs=0.1)


def test_depth_agrees_with_the_truth_skeleton(walk):
    sim = Simulator(walk, "rigs/makehuman/rig.yaml", seed=1)
    f = sim.frame(37)
    u, v = np.rint(sim.camera.project(f.truth[J["TORSO"]])).astype(int)
    patch = f.depth[v - 2:v + 3, u - 2:u + 3].astype(float)
    z = np.median(patch[patch > 0]) / 1000
    # the torso joint lies inside the body, 5–20 cm behind the front surface the sensor sees
    assert 0.03 < f.truth[J["TORSO"], 2] - z < 0.2


def test_reproducible_per_frame_and_seed(walk):
    a = Simulator(walk, "rigs/riggedfigure/rig.yaml", seed=4)
    b = Simulator(walk, "rigs/riggedfigure/rig.yaml", seed=4)
    c = Simulator(walk, "rigs/riggedfigure/rig.yaml", seed=5)
    a.frame(3)
    assert np.array_equal(a.frame(20).depth, b.frame(20).depth)         # whatever was rendered before
    assert not np.array_equal(a.frame(20).depth, c.frame(20).depth)


def test_640x480(walk):
    sim = Simulator(walk, "rigs/riggedfigure/rig.yaml", KinectV1.create("640x480"))
    f = sim.frame(0)
    assert f.depth.shape == (480, 640)
    small = Simulator(walk, "rigs/riggedfigure/rig.yaml").frame(0)
    ratio = (f.labels >= 3).sum() / (small.labels >= 3).sum()
    assert ratio == pytest.approx(4.0, rel=0.1)                 # twice the focal length, four times the pixels


def test_motion_from_pose_and_skeleton_bags_matches_the_bvh(walk, tmp_path):
    rig = load_rig("rigs/makehuman/rig.yaml")
    bvh = load_motion(walk, rig)
    poses = tmp_path / "poses.mcap"
    with BagWriter(poses) as bag:
        for k in range(len(bvh)):
            bag.add("/pose", msg.Pose(rig="makehuman", rotations=bvh.rotations[k].astype(np.float32),
                                      root_translation=bvh.root_translation[k].astype(np.float32),
                                      joint_flags=np.zeros(rig.n_joints, np.uint8), stamp=100.0 + k / 30))
    from_poses = load_motion(poses, rig)
    assert from_poses.kind == "pose" and len(from_poses) == len(bvh)
    assert np.allclose(from_poses.rotations, bvh.rotations, atol=1e-6)
    from nodes.bag.importers import import_bvh
    skel = tmp_path / "skeleton.mcap"
    import_bvh(walk, skel, start=50.0)
    from_skel = load_motion(skel, rig)
    assert from_skel.kind == "skeleton" and len(from_skel) == len(bvh)
    # /skeleton/truth: the same positions, stored as float32 — the same motion within a fraction of a
    # degree per joint (the retarget's straight-limb twist hint reacts to the last bits)
    dots = np.abs(np.sum(from_skel.rotations * bvh.rotations, axis=-1)).clip(0, 1)
    assert np.degrees(2 * np.arccos(dots)).max() < 0.5
    # a /pose bag of another rig is refused with what was expected
    with pytest.raises(UserError, match="rig 'riggedfigure'"):
        load_motion(poses, load_rig("rigs/riggedfigure/rig.yaml"))


@pytest.mark.parametrize("make, expected", [
    (lambda d: d / "missing.bvh", "not found"),
    (lambda d: (d / "clip.txt").write_text("hello") and d / "clip.txt", "expected a .bvh file or an .mcap bag"),
    (lambda d: (d / "bad.bvh").write_text("HIERARCHY\nROOT Hips\n{\n") and d / "bad.bvh", "bad.bvh"),
])
def test_bad_clips_are_one_line_errors(tmp_path, make, expected):
    with pytest.raises(UserError) as e:
        Simulator(make(tmp_path), "rigs/riggedfigure/rig.yaml")
    assert expected in str(e.value) and "\n" not in str(e.value)


def test_bad_placement_is_refused(walk):
    with pytest.raises(UserError, match="distance"):
        Simulator(walk, "rigs/riggedfigure/rig.yaml", distance=0.1)


def test_play_area_keeps_a_walk_in_view_without_jumps(walk):
    free = Simulator(walk, "rigs/riggedfigure/rig.yaml", play_area=None)
    kept = Simulator(walk, "rigs/riggedfigure/rig.yaml", play_area=0.5)
    def pelvis(sim):
        return 0.5 * (sim.truth_world[:, J["L_HIP"]] + sim.truth_world[:, J["R_HIP"]])
    travel = np.ptp(pelvis(free)[:, 2])
    assert travel > 2.0                                        # the walk crosses more than 2 m
    p = pelvis(kept)
    assert np.ptp(p[:, 2]) < 1.0 + 0.3 and np.abs(p[:, 0]).max() < 0.5 + 0.3
    step = np.linalg.norm(np.diff(p, axis=0), axis=1)
    assert step.max() < 1.5 * np.linalg.norm(np.diff(pelvis(free), axis=0), axis=1).max()   # no jumps
    # the body moves with its truth: the mesh's lowest point stays under the feet
    f = kept.frame(60)
    assert abs(f.vertices[:, 0].mean() - f.truth_world[:, 0].mean()) < 0.15
    uv = kept.camera.project(f.truth)
    assert ((uv[:, 0] >= 0) & (uv[:, 0] < 320) & (uv[:, 1] >= 0) & (uv[:, 1] < 240)).all()

"""The stream → files glue shared by the node and the verb: period learnt from the stamps, gaps
held in the BVH (not in the GLB, whose keyframes carry their times), bad stamps skipped."""

from __future__ import annotations

import numpy as np
import pygltflib
import pytest

from nodes.bag.bvh import bvh_local_rotations, read_bvh
from nodes.errors import UserError
from nodes.export.take_writer import TakeWriter, missing_periods
from nodes.rig import load_rig
from nodes.rig.forward_kinematics import quaternions_to_matrices
from tests.export.test_bvh_writer import angle_deg, random_poses


def test_live_stream_learns_its_rate_and_holds_gaps_in_the_bvh(tmp_path):
    rig = load_rig("rigs/humanoid/rig.yaml")
    q, tr = random_poses(rig, 30, seed=5, spread=0.8)
    rng = np.random.default_rng(0)
    # 25 Hz with ±2 ms jitter, 4 frames lost after frame 12, a duplicate and a step back
    steps = np.r_[np.zeros(1), np.full(29, 0.04)] + np.r_[0, rng.uniform(-0.002, 0.002, 29)]
    steps[13] += 4 * 0.04
    stamps = 1.7e9 + np.cumsum(steps)
    w = TakeWriter(rig, bvh=tmp_path / "s.bvh", gltf=tmp_path / "s.glb")
    for t in range(30):
        assert w.add(stamps[t], q[t], tr[t])
        if t == 20:
            assert not w.add(stamps[t], q[t], tr[t]) and not w.add(stamps[t] - 1.0, q[t], tr[t])
    w.close()
    assert w.frames == 30 and w.held == 4 and w.skipped == 2
    clip = read_bvh(tmp_path / "s.bvh", unit_m=1.0)
    assert clip.n_frames == 34 and clip.frame_time == pytest.approx(0.04, abs=0.002)
    idx = [clip.index(n) for n in rig.joint_names]
    expected = np.concatenate([q[:13], np.repeat(q[12:13], 4, axis=0), q[13:]])
    assert angle_deg(quaternions_to_matrices(expected), bvh_local_rotations(clip)[:, idx]).max() <= 0.01
    doc = pygltflib.GLTF2().load(str(tmp_path / "s.glb"))
    assert doc.accessors[doc.animations[0].samplers[0].input].count == 30


def test_missing_periods():
    assert missing_periods(1 / 30 * 1.3, 1 / 30) == 0
    assert missing_periods(2 / 30, 1 / 30) == 1
    assert missing_periods(5.02 / 30, 1 / 30) == 4
    assert missing_periods(1.0, 0.0) == 0


def test_outputs_are_required(tmp_path):
    rig = load_rig("rigs/humanoid/rig.yaml")
    with pytest.raises(UserError, match="BVH and/or"):
        TakeWriter(rig)
    with pytest.raises(UserError, match="units"):
        TakeWriter(rig, bvh=tmp_path / "a.bvh", units="ft")

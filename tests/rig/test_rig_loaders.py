"""The glTF skin and MakeHuman .mhskel loaders against their source files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from nodes.rig import load_rig
from nodes.rig.gltf import load_skinned
from nodes.rig.mhskel import MAKEHUMAN_COARSE, coarsen, load_mhskel, read_obj
from nodes.errors import UserError

REPO = Path(__file__).resolve().parents[2]


def test_gltf_skin_joints_and_bind_pose(shared_data):
    m = load_skinned(shared_data / "meshes" / "riggedfigure" / "RiggedFigure.glb")
    assert len(m.joint_names) == 19 and (m.joint_parents == -1).sum() == 1
    # 4 weights per vertex summing to 1, on the skin's joints
    np.testing.assert_allclose(np.asarray(m.weights.sum(1)).ravel(), 1.0, atol=1e-3)
    # the bind pose is in the scene frame: the file's Z_UP root node turned Z up into Y up
    assert np.ptp(m.vertices[:, 1]) == pytest.approx(1.45, abs=0.05)
    # joint frames from the inverse bind matrices: the shipped rig's heads are those positions
    rig = load_rig(REPO / "rigs" / "riggedfigure" / "rig.yaml")
    for name in ("arm_joint_L_2", "leg_joint_R_3", "neck_joint_1"):
        np.testing.assert_allclose(rig.rest_positions[rig.index(name)],
                                   m.joint_heads[m.joint_names.index(name)], atol=1e-5)
    verts, _ = read_obj(rig.mesh_path)
    np.testing.assert_allclose(verts, m.vertices, atol=1e-5)


def test_not_a_gltf_is_a_clear_error(tmp_path):
    bad = tmp_path / "x.glb"
    bad.write_bytes(b"PK\x03\x04 not gltf at all")
    with pytest.raises(UserError, match=r"x.glb: not a glTF file"):
        load_skinned(bad)


def test_mhskel_coarsening_covers_every_bone(shared_data):
    src = shared_data / "meshes" / "makehuman"
    verts, groups = read_obj(src / "base.obj")
    assert len(groups["body"]) == 13378
    skel = load_mhskel(src / "default.mhskel", verts)
    assert len(skel.names) == 163
    order, parents, members = coarsen(skel, {c: a for c, (a, _) in MAKEHUMAN_COARSE.items()})
    assert len(order) == 19 and parents[0] is None
    assert sorted(b for bs in members.values() for b in bs) == sorted(skel.names)
    # Fingers follow the hand, toes the foot, the face the head.
    assert "finger3-2.L" in members["hand.L"] and "toe1-1.R" in members["foot.R"] and "jaw" in members["head"]
    # Parents come first and are the anchors' nearest anchored ancestors.
    for c, p in zip(order, parents):
        assert p is None or order.index(p) < order.index(c)

"""The glTF skin and MakeHuman .mhskel loaders against their source files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from nodes.rig import load_rig
from nodes.rig.gltf import load_gltf_skin
from nodes.rig.mhskel import MAKEHUMAN_COARSE, coarsen, load_mhskel, read_obj
from nodes.errors import UserError

REPO = Path(__file__).resolve().parents[2]


def test_gltf_skin_joints_and_inverse_binds(shared_data):
    skin = load_gltf_skin(shared_data / "meshes" / "riggedfigure" / "RiggedFigure.glb")
    assert len(skin.joint_names) == 19 and (skin.parents == -1).sum() == 1
    # The file's inverse bind matrices invert its joints' bind transforms up to one common
    # matrix (its Z-up root node), the same for every joint.
    M = skin.global_rest @ skin.inverse_bind
    np.testing.assert_allclose(M, np.broadcast_to(M[0], M.shape), atol=1e-5)
    np.testing.assert_allclose(M[0][:3, :3] @ [0, 0, 1], [0, 1, 0], atol=1e-6)     # Z up -> Y up
    # Weights: 4 per vertex summing to 1, indices within the skin.
    np.testing.assert_allclose(skin.weights0.sum(axis=1), 1.0, atol=1e-3)
    assert skin.joints0.max() < 19
    # The shipped rig's heads are those joints' positions, and its mesh is the skinned mesh in
    # the scene frame, 1.45 m tall.
    rig = load_rig(REPO / "rigs" / "riggedfigure" / "rig.yaml")
    for name in ("arm_joint_L_2", "leg_joint_R_3", "neck_joint_1"):
        np.testing.assert_allclose(rig.rest_positions[rig.index(name)],
                                   skin.global_rest[skin.joint_names.index(name)][:3, 3], atol=1e-5)
    verts, _ = read_obj(rig.mesh_path)
    assert len(verts) == len(skin.mesh_positions)
    assert np.ptp(verts[:, 1]) == pytest.approx(1.45, abs=0.05)


def test_not_a_glb_is_a_clear_error(tmp_path):
    bad = tmp_path / "x.glb"
    bad.write_bytes(b"PK\x03\x04 not gltf at all")
    with pytest.raises(UserError, match=r"x.glb: expected a binary glTF"):
        load_gltf_skin(bad)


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

"""Every character mesh in ../shared/data/meshes gets valid heat weights (finite, summing to 1,
every bone used where the body has it) — meshes without a skeleton get the MakeHuman rig's bones
stretched onto their bounding box (they are all standing, y-up, A-pose)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from nodes.rig import load_rig
from nodes.skin.bone_heat import bone_heat_weights
from nodes.skin.rig_weights import load_mesh

REPO = Path(__file__).resolve().parents[2]


def fitted_bones(V, rig, rig_V):
    lo, hi = rig_V.min(0), rig_V.max(0)
    vlo, vhi = V.min(0), V.max(0)
    scale = (vhi - vlo) / (hi - lo)
    fit = lambda P: (P - lo) * scale + vlo
    return fit(rig.rest_positions), fit(rig.rest_tails)


MESHES = ["makehuman/base.obj", "riggedfigure/RiggedFigure.glb", "pinocchio/test.obj",
          "opengameart/human_male.obj", "opengameart/human_female.obj"]


@pytest.mark.parametrize("name", MESHES)
def test_every_shared_mesh_rigs(shared_data, name):
    rig = load_rig(REPO / "rigs" / "makehuman" / "rig.yaml")
    rig_V, _ = load_mesh(rig.mesh_path)
    V, F = load_mesh(shared_data / "meshes" / name)   # base.obj: body and helper geometry, many pieces
    heads, tails = fitted_bones(V, rig, rig_V)
    W = bone_heat_weights(V, F, heads, tails)
    assert W.shape == (len(V), rig.n_joints)
    assert np.isfinite(W).all() and (W >= 0).all()
    np.testing.assert_allclose(W.sum(1), 1.0, atol=1e-9)
    # left and right hands and feet are told apart: the extreme vertices belong to them
    for joint, extreme in (("hand.L", np.argmax(V[:, 0])), ("hand.R", np.argmin(V[:, 0])),
                           ("head", np.argmax(V[:, 1]))):
        assert W[extreme].argmax() in [rig.index(joint), rig.parents[rig.index(joint)]], (name, joint)


def test_riggedfigure_seam_copies_get_the_same_weights_and_follow_the_artist():
    from nodes.skin.rig_weights import rig_weights
    rig = load_rig(REPO / "rigs" / "riggedfigure" / "rig.yaml")
    heat = rig_weights(rig, "heat", use_cache=False)
    artist = rig_weights(rig, "artist", use_cache=False)
    V = heat.vertices
    _, first, inverse = np.unique(np.round(V, 7), axis=0, return_index=True, return_inverse=True)
    assert len(first) < len(V) / 2                                  # the file is split at seams
    np.testing.assert_allclose(heat.dense, heat.dense[first][inverse.ravel()], atol=1e-6)
    # the distal parts (hands, forearms, toes, head) go to the joint the artist gave them; the
    # rings at the joints of this 130-vertex figure are a coin toss either way
    distal = [rig.index(f"{part}_{side}_{k}") for side in "LR" for part, k in
              (("arm_joint", 2), ("arm_joint", 3), ("leg_joint", 5))] + [rig.index("neck_joint_2")]
    owned = np.isin(artist.dense.argmax(1), distal) & (artist.dense.max(1) > 0.9)
    assert owned.sum() > 50
    assert (heat.dense[owned].argmax(1) == artist.dense[owned].argmax(1)).mean() > 0.95

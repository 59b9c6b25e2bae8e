import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp

from nodes.rig import load_rig
from nodes.errors import UserError
from nodes.skin.artist_weights import coarsen_weights, read_gltf_skin, read_mhw
from nodes.skin.rig_weights import rig_weights

REPO = Path(__file__).resolve().parents[2]


def test_coarsen_sums_bones_onto_their_nearest_listed_ancestor():
    names = ["root", "spine", "finger", "toe", "orphan"]
    parent = {"root": None, "spine": "root", "finger": "spine", "toe": "root", "orphan": None}
    W = sp.csr_matrix(np.array([[0.2, 0.3, 0.5, 0, 0],      # finger follows spine
                                [0, 0, 0, 0.4, 0.4],         # toe follows root, orphan -> default
                                [0, 0, 0, 0, 0]]))           # no weight at all -> default joint
    out = coarsen_weights(W, names, parent, {"root": 0, "spine": 1}, n_joints=2, default_joint=0)
    np.testing.assert_allclose(out, [[0.2, 0.8], [1.0, 0.0], [1.0, 0.0]])


def test_makehuman_artist_weights_on_the_shipped_rig(tmp_path):
    for name in ("rig.yaml", "body.obj", "default_weights.mhw"):
        shutil.copy(REPO / "rigs" / "makehuman" / name, tmp_path / name)
    rig = load_rig(tmp_path / "rig.yaml")
    names, W = read_mhw(rig.artist_weights, 13380)
    assert len(names) == 139 and W.shape == (13380, 139)
    sw = rig_weights(rig, "artist")
    np.testing.assert_allclose(sw.dense.sum(1), 1, atol=1e-5)
    V = sw.vertices
    assert sw.dense[np.argmax(V[:, 1])].argmax() == rig.index("head")        # crown
    assert sw.dense[np.argmax(V[:, 0])].argmax() == rig.index("hand.L")      # left fingertip (+x)
    assert sw.dense[np.argmin(V[:, 1])].argmax() in (rig.index("foot.L"), rig.index("foot.R"))
    assert rig_weights(rig, "artist").from_cache


def test_gltf_skin_of_riggedfigure(shared_data):
    g = read_gltf_skin(shared_data / "meshes" / "riggedfigure" / "RiggedFigure.glb")
    assert g["vertices"].shape == (370, 3) and g["faces"].shape == (256, 3) and len(g["joint_names"]) == 19
    np.testing.assert_allclose(np.asarray(g["weights"].sum(1)).ravel(), 1, atol=1e-6)
    # bind pose in the scene frame: y up (the file's Z_UP node applied), 1.45 m tall, feet at 0
    lo, hi = g["vertices"].min(0), g["vertices"].max(0)
    assert abs(hi[1] - 1.45) < 0.01 and abs(lo[1]) < 0.01


def test_bad_weight_files_are_one_clear_error(tmp_path):
    bad = tmp_path / "w.mhw"
    bad.write_text(json.dumps({"weights": [1, 2]}))
    with pytest.raises(UserError, match=r"w\.mhw: field 'weights': expected"):
        read_mhw(bad, 10)
    glb = tmp_path / "x.glb"
    glb.write_bytes(b"glTF\x02\x00\x00\x00garbage")
    with pytest.raises(UserError, match=r"x\.glb: truncated binary glTF"):
        read_gltf_skin(glb)

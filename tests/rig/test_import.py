"""`depthpuppet rig import` / `rig check` as a user runs them (real processes), on the shared
characters; bad input gives one line naming the file and exit status 2."""

from __future__ import annotations

import json
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from nodes.rig import load_rig
from nodes.rig.importer import import_character
from nodes.skin.rig_weights import rig_weights

REPO = Path(__file__).resolve().parents[2]


def cli(*args):
    return subprocess.run([sys.executable, "-m", "nodes.cli", "rig", *args], capture_output=True, text=True,
                          cwd=REPO, timeout=600)


def test_import_witch_gltf_in_one_command(shared_data, tmp_path):
    res = cli("import", str(shared_data / "meshes" / "quaternius_witch" / "Witch.gltf"), "-o", str(tmp_path / "w"))
    assert res.returncode == 0, res.stderr
    assert "upperarm.L <- UpperArm.L" in res.stdout and "hips <- Hips" in res.stdout
    rig = load_rig(tmp_path / "w" / "rig.yaml")
    assert rig.n_joints == 19 and (tmp_path / "w" / "weights.heat.npz").is_file()
    # artist weights: unlisted finger bones follow their nearest mapped ancestor, the wrist
    assert "Index3.L" in rig.artist_bones["hand.L"] and "Thumb1.R" in rig.artist_bones["hand.R"]
    art = rig_weights(rig, "artist")
    assert len(art.vertices) == 13884
    tips = np.argmax(art.vertices[:, 0])                      # left fingertip (+x: the character's left)
    assert art.dense[tips].argmax() == rig.index("hand.L")
    # rig check: the mapping and a picture
    chk = cli("check", str(tmp_path / "w" / "rig.yaml"), "--png", str(tmp_path / "w.png"))
    assert chk.returncode == 0, chk.stderr
    assert "hand.L" in chk.stdout and (tmp_path / "w.png").stat().st_size > 5000


def test_rigify_metarig_glb_is_turned_to_face_forward(shared_data, tmp_path):
    r = import_character(shared_data / "meshes" / "male_base_mesh" / "male_base_mesh.glb", tmp_path / "m", build=False)
    assert r.mapping["head"] == "spine.005" and r.mapping["upperarm.L"] == "upper_arm.L"
    rig = load_rig(r.rig_file)
    # canonical frame: forward +z, the character's left (+x) holds the .L arm, toes ahead of ankles
    assert rig.forward.tolist() == [0, 0, 1] and rig.rest_positions[rig.index("hand.L")][0] > 0.3
    foot = rig.index("foot.L")
    assert rig.rest_tails[foot][2] > rig.rest_positions[foot][2]


@pytest.mark.parametrize("rel, units", [("opengameart/human_female.obj", "dm"), ("pinocchio/test.obj", None)])
def test_bare_obj_gets_an_embedded_skeleton(shared_data, tmp_path, rel, units):
    r = import_character(shared_data / "meshes" / rel, tmp_path / "o", build=False)
    assert r.kind == "embedded" and (units is None or r.units == units)
    assert 1.6 < r.height_m < 1.9
    rig = load_rig(r.rig_file)
    P = {n: rig.rest_positions[rig.index(n)] for n in rig.joint_names}
    for s, x in (("L", 1), ("R", -1)):
        assert x * P[f"hand.{s}"][0] > x * P[f"lowerarm.{s}"][0] > x * P[f"upperarm.{s}"][0] > 0
        assert P[f"upperleg.{s}"][1] > P[f"lowerleg.{s}"][1] > P[f"foot.{s}"][1]
    assert P["head"][1] > P["neck"][1] > P["chest"][1] > P["hips"][1]


def write_glb(path, doc, binary):
    js = json.dumps(doc).encode()
    js += b" " * (-len(js) % 4)
    binary += b"\0" * (-len(binary) % 4)
    body = struct.pack("<II", len(js), 0x4E4F534A) + js + struct.pack("<II", len(binary), 0x004E4942) + binary
    path.write_bytes(b"glTF" + struct.pack("<II", 2, 12 + len(body)) + body)


def test_bad_input_is_one_line(shared_data, tmp_path):
    glb = shared_data / "meshes" / "riggedfigure" / "RiggedFigure.glb"
    raw = glb.read_bytes()
    n = struct.unpack_from("<I", raw, 12)[0]
    doc = json.loads(raw[20:20 + n])
    binary = raw[28 + n:28 + n + struct.unpack_from("<I", raw, 20 + n)[0]]
    # a non-humanoid rig: the same skin with its bones renamed Bone.000…, arranged as one chain
    d = json.loads(json.dumps(doc))
    for k, j in enumerate(d["skins"][0]["joints"]):
        d["nodes"][j]["name"] = f"Bone.{k:03d}"
    write_glb(tmp_path / "creature.glb", d, binary)
    # mismatched units: inverse bind matrices of a skeleton 100 times smaller than the mesh
    ibm_acc = doc["accessors"][doc["skins"][0]["inverseBindMatrices"]]
    view = doc["bufferViews"][ibm_acc["bufferView"]]
    start = view.get("byteOffset", 0) + ibm_acc.get("byteOffset", 0)
    ibm = np.frombuffer(binary, np.float32, 16 * ibm_acc["count"], start).reshape(-1, 4, 4).copy()
    ibm[:, 3, :3] *= 100.0                       # column-major: translation in the last row
    b2 = bytearray(binary)
    b2[start:start + ibm.nbytes] = ibm.tobytes()
    write_glb(tmp_path / "units.glb", doc, bytes(b2))
    (tmp_path / "trunc.glb").write_bytes(raw[: len(raw) // 2])
    d = json.loads(json.dumps(doc))
    d["buffers"] = [{"uri": "nothere.bin", "byteLength": len(binary)}]
    (tmp_path / "nobuf.gltf").write_text(json.dumps(d))
    (tmp_path / "blob.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 3 4\nf 1 4 2\nf 2 4 3\n")
    expect = {"creature.glb": "not a humanoid skeleton", "units.glb": "mismatched units",
              "trunc.glb": "truncated", "nobuf.gltf": "missing buffer file", "blob.obj": "give --forward"}
    for name, what in expect.items():
        res = cli("import", str(tmp_path / name), "-o", str(tmp_path / ("out_" + name)), "--no-build")
        err = res.stderr.strip()
        assert res.returncode == 2 and "Traceback" not in err, (name, err)
        assert err.count("\n") == 0 and name in err and what in err, (name, err)

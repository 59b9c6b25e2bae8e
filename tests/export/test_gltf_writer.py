"""The GLB writer: the Khronos validator finds no errors, trimesh and pygltflib load what we
meant to write (mesh, skin weights, inverse binds, keyframes at the original times)."""

from __future__ import annotations

import numpy as np
import pygltflib
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from nodes.export.gltf_writer import continuous_quaternions, skin_attributes, write_glb
from nodes.rig import load_rig
from nodes.skin.rig_weights import rig_weights
from tests.export.conftest import validate_gltf


def accessor(doc: pygltflib.GLTF2, index: int) -> np.ndarray:
    acc = doc.accessors[index]
    view = doc.bufferViews[acc.bufferView]
    blob = doc.binary_blob()
    dtype = {pygltflib.FLOAT: np.float32, pygltflib.UNSIGNED_BYTE: np.uint8, pygltflib.UNSIGNED_SHORT: np.uint16,
             pygltflib.UNSIGNED_INT: np.uint32}[acc.componentType]
    width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}[acc.type]
    data = np.frombuffer(blob, dtype=dtype, count=acc.count * width, offset=view.byteOffset + (acc.byteOffset or 0))
    return data.reshape(acc.count, width) if width > 1 else data


@pytest.fixture(scope="module")
def character(tmp_path_factory):
    rig = load_rig("rigs/makehuman/rig.yaml")
    sw = rig_weights(rig, "heat")
    T = 40
    rng = np.random.default_rng(0)
    rot = Rotation.from_rotvec(rng.normal(0, 0.4, (T * rig.n_joints, 3))).as_quat(scalar_first=True)
    rot = rot.reshape(T, rig.n_joints, 4)
    rot[1::2] *= -1          # the same rotations with flipped signs: the writer must make them continuous
    # irregular timing with a gap: keyframes keep it
    times = 1.7e9 + np.cumsum(np.r_[0, np.full(T - 1, 1 / 30)]) + np.r_[np.zeros(20), np.full(T - 20, 0.2)]
    tr = rng.normal(0, 0.1, (T, 3))
    path = tmp_path_factory.mktemp("glb") / "character.glb"
    write_glb(path, joint_names=rig.joint_names, parents=rig.parents, rest_positions=rig.rest_positions,
              times=times, rotations=rot, root_translations=tr, vertices=sw.vertices, faces=sw.faces,
              joint_indices=sw.indices, joint_weights=sw.weights, name=rig.name)
    return dict(rig=rig, sw=sw, path=path, times=times, rot=rot, tr=tr)


def test_khronos_validator_finds_no_errors(character, gltf_validator):
    report = validate_gltf(gltf_validator, character["path"])
    issues = report["issues"]
    print("validator:", issues["numErrors"], "errors,", issues["numWarnings"], "warnings,", issues["numInfos"], "infos")
    assert issues["numErrors"] == 0, [m for m in issues["messages"] if m["severity"] == 0][:10]
    assert issues["numWarnings"] == 0, issues["messages"][:10]
    info = report["info"]
    assert info["animationCount"] == 1 and info["totalVertexCount"] == len(character["sw"].vertices), info


def test_trimesh_loads_the_character(character):
    scene = trimesh.load(character["path"])
    geoms = list(scene.geometry.values())
    assert len(geoms) == 1
    m = geoms[0]
    assert len(m.faces) == len(character["sw"].faces)
    # the rest mesh, in metres, as the skin node has it (vertices unchanged, same order)
    loaded = trimesh.load(character["path"], process=False)
    v = list(loaded.geometry.values())[0].vertices
    assert np.abs(np.asarray(v) - character["sw"].vertices).max() < 1e-6


def test_skin_animation_and_timing_are_what_was_given(character):
    doc = pygltflib.GLTF2().load(str(character["path"]))
    rig, sw = character["rig"], character["sw"]
    prim = doc.meshes[0].primitives[0]
    joints = accessor(doc, prim.attributes.JOINTS_0)
    weights = accessor(doc, prim.attributes.WEIGHTS_0)
    dense = np.zeros((len(sw.vertices), rig.n_joints))
    np.add.at(dense, (np.repeat(np.arange(len(joints)), 4), joints.ravel().astype(int)), weights.ravel())
    ref = np.zeros_like(dense)
    np.add.at(ref, (np.repeat(np.arange(len(joints)), 4), sw.indices.ravel()), sw.weights.ravel())
    assert np.abs(dense - ref).max() < 1e-6
    ibm = accessor(doc, doc.skins[0].inverseBindMatrices).reshape(-1, 4, 4).transpose(0, 2, 1)
    assert np.allclose(ibm, rig.inverse_bind, atol=1e-6)
    anim = doc.animations[0]
    assert len(anim.channels) == rig.n_joints + 1
    assert doc.asset.extras["depthpuppet"]["start_stamp"] == character["times"][0]
    t = accessor(doc, anim.samplers[0].input)
    assert np.abs(t - (character["times"] - character["times"][0])).max() < 1e-5
    for ch in anim.channels:
        s = anim.samplers[ch.sampler]
        assert s.interpolation == "LINEAR"
        out = accessor(doc, s.output)
        if ch.target.path == "rotation":
            j = ch.target.node
            q = out[:, [3, 0, 1, 2]]
            dots = np.abs(np.einsum("tk,tk->t", q, character["rot"][:, j]))
            assert (dots > 1 - 1e-6).all()              # the same rotations …
            assert (np.einsum("tk,tk->t", q[1:], q[:-1]) >= 0).all()   # … on one hemisphere
        else:
            assert ch.target.node == rig.root
            assert np.allclose(out, rig.rest_positions[rig.root] + character["tr"], atol=1e-6)


@pytest.mark.parametrize("rig_file, weights", [("rigs/riggedfigure/rig.yaml", "heat"),
                                               ("rigs/riggedfigure/rig.yaml", "artist"),
                                               ("rigs/makehuman/rig.yaml", "artist")])
def test_other_characters_and_artist_weights_validate(rig_file, weights, tmp_path, gltf_validator):
    from nodes.export.take_writer import TakeWriter
    rig = load_rig(rig_file)
    w = TakeWriter(rig, gltf=tmp_path / "c.glb", weights=weights)
    rng = np.random.default_rng(1)
    for t in range(10):
        w.add(1.7e9 + t / 30, Rotation.from_rotvec(rng.normal(0, 0.3, (rig.n_joints, 3))).as_quat(scalar_first=True),
              rng.normal(0, 0.1, 3))
    w.close()
    issues = validate_gltf(gltf_validator, tmp_path / "c.glb")["issues"]
    assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, issues["messages"][:5]


def test_skeleton_only_rig_gives_a_valid_glb(tmp_path, gltf_validator):
    rig = load_rig("rigs/humanoid/rig.yaml")
    T = 5
    rot = np.tile([1.0, 0, 0, 0], (T, rig.n_joints, 1))
    path = write_glb(tmp_path / "h.glb", joint_names=rig.joint_names, parents=rig.parents,
                     rest_positions=rig.rest_positions, times=np.arange(T) / 30, rotations=rot,
                     root_translations=np.zeros((T, 3)))
    assert validate_gltf(gltf_validator, path)["issues"]["numErrors"] == 0


def test_json_gltf_with_embedded_buffer_validates_and_loads(character, tmp_path, gltf_validator):
    rig, sw = character["rig"], character["sw"]
    path = write_glb(tmp_path / "c.gltf", joint_names=rig.joint_names, parents=rig.parents,
                     rest_positions=rig.rest_positions, times=character["times"], rotations=character["rot"],
                     root_translations=character["tr"], vertices=sw.vertices, faces=sw.faces,
                     joint_indices=sw.indices, joint_weights=sw.weights)
    assert path.read_bytes()[:1] == b"{"
    assert validate_gltf(gltf_validator, path)["issues"]["numErrors"] == 0
    v = list(trimesh.load(path, process=False).geometry.values())[0].vertices
    assert np.abs(np.asarray(v) - sw.vertices).max() < 1e-6


def test_skin_attributes_sum_to_one_in_float32():
    idx = np.array([[3, 1, 0, 0], [2, 0, 0, 0], [1, 2, 3, 4]])
    w = np.array([[0.5, 0.3, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0], [0.1, 0.2, 0.3, 0.4]])
    j, ww = skin_attributes(idx, w, 5)
    assert ww.dtype == np.float32 and (ww.sum(axis=1, dtype=np.float32) == np.float32(1)).all()
    assert np.allclose(ww[0], [0.625, 0.375, 0, 0]) and list(j[1]) == [0, 0, 0, 0] and ww[1, 0] == 1
    assert list(j[0, 2:]) == [0, 0]
    with pytest.raises(ValueError, match="joint indices"):
        skin_attributes(idx, w, 4)


def test_quaternion_signs_are_made_continuous():
    q = np.array([[[1.0, 0, 0, 0]], [[-0.99, -0.1, 0, 0]], [[0.98, 0.2, 0, 0]]])
    c = continuous_quaternions(q)
    assert (c[:, 0, 0] > 0).all()


def test_bad_timing_is_refused(character, tmp_path):
    rig = character["rig"]
    with pytest.raises(ValueError, match="increase"):
        write_glb(tmp_path / "x.glb", joint_names=rig.joint_names, parents=rig.parents,
                  rest_positions=rig.rest_positions, times=[0.0, 0.0], rotations=character["rot"][:2],
                  root_translations=character["tr"][:2])

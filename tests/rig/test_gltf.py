"""The one glTF reader (nodes.rig.gltf) on the shared characters and on files made from them:
.glb and .gltf, external buffers and data URIs, every skinned mesh in the bind pose, and one
clear error for each broken file."""

from __future__ import annotations

import base64
import json
import struct

import numpy as np
import pytest

from nodes.errors import UserError
from nodes.rig.gltf import load_skinned, read_gltf
from nodes.skin.artist_weights import read_gltf_skin


def split_glb(path):
    raw = path.read_bytes()
    n = struct.unpack_from("<I", raw, 12)[0]
    doc = json.loads(raw[20:20 + n])
    m = struct.unpack_from("<I", raw, 20 + n)[0]
    return doc, raw[28 + n:28 + n + m]


def test_witch_every_skinned_mesh_in_the_bind_pose(shared_data):
    m = load_skinned(shared_data / "meshes" / "quaternius_witch" / "Witch.gltf")
    # four skinned meshes (body, feet, head, legs), all their primitives: 13,884 vertices
    assert len(m.vertices) == 13884 and len({p[0] for p in m.pieces}) == 4
    assert len(m.joint_names) == 62
    np.testing.assert_allclose(np.asarray(m.weights.sum(1)).ravel(), 1, atol=1e-5)
    lo, hi = m.vertices.min(0), m.vertices.max(0)
    assert abs(lo[1]) < 0.01 and abs(hi[1] - 2.05) < 0.01         # feet at 0, hat tip at 2.05 m
    # bind pose, not the file's node pose: the seam-split copies of a vertex coincide again, so
    # welding by position leaves the ~3,520 distinct points of the intact surface (a torn body,
    # vertices placed by their dominant joint's node pose, leaves thousands more)
    from nodes.skin.mesh_cleanup import weld_vertices
    assert 3400 <= len(weld_vertices(m.vertices, m.faces)[0]) <= 3600


def test_gltf_with_external_buffer_and_data_uri_read_like_the_glb(shared_data, tmp_path):
    glb = shared_data / "meshes" / "riggedfigure" / "RiggedFigure.glb"
    ref = load_skinned(glb)
    doc, binary = split_glb(glb)
    doc["buffers"] = [{"uri": "figure%20data.bin", "byteLength": len(binary)}]
    (tmp_path / "figure data.bin").write_bytes(binary)
    (tmp_path / "ext.gltf").write_text(json.dumps(doc))
    doc["buffers"] = [{"uri": "data:application/octet-stream;base64," + base64.b64encode(binary).decode(),
                       "byteLength": len(binary)}]
    (tmp_path / "embedded.gltf").write_text(json.dumps(doc))
    for name in ("ext.gltf", "embedded.gltf"):
        m = load_skinned(tmp_path / name)
        np.testing.assert_array_equal(m.vertices, ref.vertices)
        np.testing.assert_array_equal(m.faces, ref.faces)
        assert (m.weights != ref.weights).nnz == 0 and m.joint_names == ref.joint_names
    # artist weights read through the same reader: same vertices, same order
    g = read_gltf_skin(tmp_path / "ext.gltf")
    np.testing.assert_array_equal(g["vertices"], ref.vertices)
    assert g["joint_parents"]["arm_joint_L_2"] == "arm_joint_L_1"


def test_broken_files_are_one_line_naming_the_file(shared_data, tmp_path):
    glb = shared_data / "meshes" / "riggedfigure" / "RiggedFigure.glb"
    doc, binary = split_glb(glb)
    cases = {}
    (tmp_path / "trunc.glb").write_bytes(glb.read_bytes()[:5000])
    cases["trunc.glb"] = "truncated binary glTF"
    d = dict(doc, buffers=[{"uri": "gone.bin", "byteLength": len(binary)}])
    (tmp_path / "missing.gltf").write_text(json.dumps(d))
    cases["missing.gltf"] = "missing buffer file"
    (tmp_path / "cut.gltf").write_text(json.dumps(doc)[:300])
    cases["cut.gltf"] = "invalid JSON"
    d = {k: v for k, v in doc.items() if k != "skins"}
    d["buffers"] = [{"uri": "b.bin", "byteLength": len(binary)}]
    (tmp_path / "b.bin").write_bytes(binary)
    d["nodes"] = [{k: v for k, v in n.items() if k != "skin"} for n in doc["nodes"]]
    (tmp_path / "noskin.gltf").write_text(json.dumps(d))
    cases["noskin.gltf"] = "no skin"
    d = dict(doc, buffers=[{"uri": "short.bin", "byteLength": len(binary)}])
    (tmp_path / "short.bin").write_bytes(binary[: len(binary) // 2])
    (tmp_path / "short.gltf").write_text(json.dumps(d))
    cases["short.gltf"] = "truncated"
    for name, what in cases.items():
        with pytest.raises(UserError) as e:
            load_skinned(tmp_path / name)
        text = str(e.value)
        assert name in text and what in text and "\n" not in text, text


def test_sparse_and_normalized_accessors(tmp_path):
    # a 4-vertex accessor of zeros with two sparse overrides, and normalized uint8 weights
    idx = np.array([1, 3], np.uint16).tobytes()
    vals = np.array([[1, 2, 3], [4, 5, 6]], np.float32).tobytes()
    w = np.array([255, 0, 128, 127], np.uint8).tobytes()
    buf = idx + vals + w
    doc = {"asset": {"version": "2.0"}, "buffers": [{"byteLength": len(buf),
           "uri": "data:application/octet-stream;base64," + base64.b64encode(buf).decode()}],
           "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 4},
                           {"buffer": 0, "byteOffset": 4, "byteLength": 24},
                           {"buffer": 0, "byteOffset": 28, "byteLength": 4}],
           "accessors": [{"componentType": 5126, "type": "VEC3", "count": 4,
                          "sparse": {"count": 2, "indices": {"bufferView": 0, "componentType": 5123},
                                     "values": {"bufferView": 1}}},
                         {"componentType": 5121, "type": "VEC4", "count": 1, "bufferView": 2, "normalized": True}]}
    (tmp_path / "s.gltf").write_text(json.dumps(doc))
    g = read_gltf(tmp_path / "s.gltf")
    np.testing.assert_array_equal(g.accessor(0), [[0, 0, 0], [1, 2, 3], [0, 0, 0], [4, 5, 6]])
    np.testing.assert_allclose(g.accessor(1), [[1.0, 0.0, 128 / 255, 127 / 255]])

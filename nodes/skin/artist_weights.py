"""Importing an artist's skin weights and coarsening them onto a rig's joints.

Readers:

* MakeHuman ``.mhw`` (JSON, ``{"weights": {bone: [[vertex, weight], …]}}``, vertex indices into
  the full ``base.obj`` vertex list — indices past the body, i.e. helper geometry, are dropped);
* glTF 2.0 skins (``.glb`` or ``.gltf`` with embedded/adjacent buffers): ``JOINTS_0``/``WEIGHTS_0``
  of a mesh's primitives, joint names from the skin's node names (glTF 2.0 spec, §3.7.3).

:func:`coarsen_weights` sums the weights of every artist bone onto the rig joint it maps to —
its own mapping or that of its nearest mapped ancestor — and renormalises (MakeHuman's own
weights do not all sum to 1).
"""

from __future__ import annotations

import base64
import json
import struct
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from nodes.errors import UserError

__all__ = ["read_mhw", "read_gltf_skin", "coarsen_weights"]


def read_mhw(path: str | Path, n_vertices: int) -> tuple[list[str], sp.csr_matrix]:
    """MakeHuman weights → (bone names, (n_vertices, B) sparse weights)."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
        table = doc["weights"]
        if not isinstance(table, dict):
            raise TypeError
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise UserError(f"{path}: field 'weights': expected a JSON object of bone -> [[vertex, weight], …] ({e})") from None
    names, rows, cols, vals = [], [], [], []
    for b, (name, pairs) in enumerate(table.items()):
        arr = np.asarray(pairs, dtype=np.float64).reshape(-1, 2)
        keep = (arr[:, 0] >= 0) & (arr[:, 0] < n_vertices)
        names.append(name)
        rows.append(arr[keep, 0].astype(np.int64))
        cols.append(np.full(int(keep.sum()), b))
        vals.append(arr[keep, 1])
    W = sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(n_vertices, len(names))).tocsr()
    return names, W


_COMPONENT = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


def _load_gltf(path: Path) -> tuple[dict, list[bytes]]:
    raw = path.read_bytes()
    if raw[:4] == b"glTF":
        offset, doc, chunks = 12, None, []
        while offset < len(raw):
            length, kind = struct.unpack_from("<I4s", raw, offset)
            body = raw[offset + 8: offset + 8 + length]
            if kind == b"JSON":
                doc = json.loads(body)
            else:
                chunks.append(body)
            offset += 8 + length
        buffers = []
        for i, buf in enumerate(doc.get("buffers", [])):
            buffers.append(chunks[0] if "uri" not in buf else _uri_bytes(path, buf["uri"]))
        return doc, buffers
    doc = json.loads(raw)
    return doc, [_uri_bytes(path, b["uri"]) for b in doc.get("buffers", [])]


def _uri_bytes(path: Path, uri: str) -> bytes:
    if uri.startswith("data:"):
        return base64.b64decode(uri.split(",", 1)[1])
    return (path.parent / uri).read_bytes()


def _accessor(doc: dict, buffers: list[bytes], index: int) -> np.ndarray:
    acc = doc["accessors"][index]
    view = doc["bufferViews"][acc["bufferView"]]
    dtype = np.dtype(_COMPONENT[acc["componentType"]])
    width = _WIDTH[acc["type"]]
    start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    stride = view.get("byteStride", dtype.itemsize * width)
    data = np.ndarray((acc["count"], width), dtype=dtype, buffer=buffers[view["buffer"]],
                      offset=start, strides=(stride, dtype.itemsize)).copy()
    if acc.get("normalized") and dtype.kind in "iu":
        data = data.astype(np.float64) / np.iinfo(dtype).max
    return data


def _node_world_matrices(doc: dict) -> np.ndarray:
    """(N,4,4) world matrix of every glTF node in its rest (file) pose: matrix or T·R·S (§3.5.2)."""
    from scipy.spatial.transform import Rotation
    nodes = doc["nodes"]
    local = np.tile(np.eye(4), (len(nodes), 1, 1))
    for i, n in enumerate(nodes):
        if "matrix" in n:
            local[i] = np.asarray(n["matrix"], dtype=np.float64).reshape(4, 4).T   # column-major
        else:
            local[i, :3, :3] = (Rotation.from_quat(n.get("rotation", [0, 0, 0, 1])).as_matrix()
                                * np.asarray(n.get("scale", [1, 1, 1]), dtype=np.float64))
            local[i, :3, 3] = n.get("translation", [0, 0, 0])
    parent = {c: i for i, n in enumerate(nodes) for c in n.get("children", [])}
    world = np.full_like(local, np.nan)

    def resolve(i):
        if np.isnan(world[i, 0, 0]):
            world[i] = local[i] if i not in parent else resolve(parent[i]) @ local[i]
        return world[i]

    for i in range(len(nodes)):
        resolve(i)
    return world


def read_gltf_skin(path: str | Path, mesh: int = 0) -> dict:
    """A skinned glTF mesh: ``{"vertices" (V,3), "faces" (F,3), "joint_names" [J],
    "weights" (V,J) sparse}`` — primitives concatenated in file order, joints in the order of the
    skin that uses the mesh. Vertices are in the scene's world frame in the bind pose: each is
    taken through ``world(joint) · inverseBind(joint)`` of its dominant joint (glTF §3.7.3.3: a
    skinned mesh's own node transform is ignored)."""
    path = Path(path)
    try:
        doc, buffers = _load_gltf(path)
        skin_index = next(n["skin"] for n in doc["nodes"] if n.get("mesh") == mesh and "skin" in n)
        skin = doc["skins"][skin_index]
        joint_names = [doc["nodes"][j].get("name", f"joint{j}") for j in skin["joints"]]
        verts, faces, rows, cols, vals, base = [], [], [], [], [], 0
        for prim in doc["meshes"][mesh]["primitives"]:
            attrs = prim["attributes"]
            P = _accessor(doc, buffers, attrs["POSITION"]).astype(np.float64)
            idx = (_accessor(doc, buffers, prim["indices"]).ravel() if "indices" in prim
                   else np.arange(len(P)))
            js = _accessor(doc, buffers, attrs["JOINTS_0"]).astype(np.int64)
            ws = _accessor(doc, buffers, attrs["WEIGHTS_0"]).astype(np.float64)
            verts.append(P)
            faces.append(idx.reshape(-1, 3).astype(np.int64) + base)
            rows.append(np.repeat(np.arange(len(P)) + base, js.shape[1]))
            cols.append(js.ravel())
            vals.append(ws.ravel())
            base += len(P)
    except StopIteration:
        raise UserError(f"{path}: field 'skins': expected a skin on a node using mesh {mesh}") from None
    except (OSError, ValueError, KeyError, IndexError, TypeError, AttributeError, struct.error) as e:
        raise UserError(f"{path}: expected a glTF 2.0 file with a skinned mesh ({type(e).__name__}: {e})") from None
    W = sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(base, len(joint_names))).tocsr()
    P = np.concatenate(verts)
    if "inverseBindMatrices" in skin:
        ibm = _accessor(doc, buffers, skin["inverseBindMatrices"]).reshape(-1, 4, 4).transpose(0, 2, 1)
    else:
        ibm = np.tile(np.eye(4), (len(joint_names), 1, 1))
    bind = _node_world_matrices(doc)[skin["joints"]] @ ibm                     # (J,4,4)
    dominant = np.asarray(W.argmax(axis=1)).ravel()
    P = np.einsum("vij,vj->vi", bind[dominant, :3, :3], P) + bind[dominant, :3, 3]
    return {"vertices": P, "faces": np.concatenate(faces),
            "joint_names": joint_names, "weights": W}


def coarsen_weights(W, bone_names: list[str], bone_parent: dict[str, str | None],
                    bone_to_joint: dict[str, int], n_joints: int, default_joint: int = 0) -> np.ndarray:
    """Sum artist-bone weights onto rig joints: (V,B) → (V,J) dense, rows renormalised.

    A bone goes to ``bone_to_joint[bone]`` if listed, else to that of its nearest listed ancestor
    (``bone_parent``), else to ``default_joint``. Vertices with no weight at all get
    ``default_joint``."""
    def owner(bone):
        seen = set()
        while bone is not None and bone not in seen:
            if bone in bone_to_joint:
                return bone_to_joint[bone]
            seen.add(bone)
            bone = bone_parent.get(bone)
        return default_joint

    cols = np.array([owner(b) for b in bone_names], dtype=np.int64)
    S = sp.coo_matrix((np.ones(len(cols)), (np.arange(len(cols)), cols)), shape=(len(cols), n_joints))
    out = np.asarray((sp.csr_matrix(W) @ S).todense(), dtype=np.float64)
    np.clip(out, 0.0, None, out=out)
    total = out.sum(1)
    out[total <= 0, default_joint] = 1.0
    total[total <= 0] = 1.0
    return out / total[:, None]

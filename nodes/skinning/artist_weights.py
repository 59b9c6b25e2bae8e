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

from nodes.runtime.errors import UserError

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


def read_gltf_skin(path: str | Path, mesh: int = 0) -> dict:
    """A skinned glTF mesh: ``{"vertices" (V,3), "faces" (F,3), "joint_names" [J],
    "weights" (V,J) sparse}`` — primitives concatenated in file order, positions in the mesh's
    own (node-local) coordinates, joints in the order of the skin that uses the mesh."""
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
    except (OSError, ValueError, KeyError, IndexError, TypeError) as e:
        raise UserError(f"{path}: expected a glTF 2.0 file with a skinned mesh ({type(e).__name__}: {e})") from None
    W = sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(base, len(joint_names))).tocsr()
    return {"vertices": np.concatenate(verts), "faces": np.concatenate(faces),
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

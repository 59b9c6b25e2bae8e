"""Importing an artist's skin weights and coarsening them onto a rig's joints.

Readers:

* MakeHuman ``.mhw`` (JSON, ``{"weights": {bone: [[vertex, weight], …]}}``, vertex indices into
  the full ``base.obj`` vertex list — indices past the body, i.e. helper geometry, are dropped);
* glTF 2.0 skins (``.glb`` or ``.gltf``): ``JOINTS_n``/``WEIGHTS_n`` of every skinned mesh, joint
  names and hierarchy from the skin's nodes (glTF 2.0 spec, §3.7.3), read by :mod:`nodes.rig.gltf`.

:func:`coarsen_weights` sums the weights of every artist bone onto the rig joint it maps to —
its own mapping or that of its nearest mapped ancestor — and renormalises (MakeHuman's own
weights do not all sum to 1).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from nodes.errors import UserError

__all__ = ["read_mhw", "read_gltf_skin", "coarsen_weights"]


def read_mhw(path: str | Path, n_vertices: int) -> tuple[list[str], sp.csr_matrix]:
    """MakeHuman weights → (bone names, (n_vertices, B) sparse weights)."""
    import scipy.sparse as sp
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


def read_gltf_skin(path: str | Path) -> dict:
    """A skinned glTF character: ``{"vertices" (V,3), "faces" (F,3), "joint_names" [J],
    "joint_parents" {name: parent or None}, "weights" (V,J) sparse}`` — every skinned mesh merged
    in the bind pose, through the project's one glTF reader (:func:`nodes.rig.gltf.load_skinned`),
    so the vertex order is the one ``rig import`` writes to ``mesh.obj``."""
    from nodes.rig.gltf import load_skinned
    m = load_skinned(path)
    return {"vertices": m.vertices, "faces": m.faces, "joint_names": list(m.joint_names),
            "joint_parents": m.parent_names(), "weights": m.weights}


def coarsen_weights(W, bone_names: list[str], bone_parent: dict[str, str | None],
                    bone_to_joint: dict[str, int], n_joints: int, default_joint: int = 0) -> np.ndarray:
    """Sum artist-bone weights onto rig joints: (V,B) → (V,J) dense, rows renormalised.

    A bone goes to ``bone_to_joint[bone]`` if listed, else to that of its nearest listed ancestor
    (``bone_parent``), else to ``default_joint``. Vertices with no weight at all get
    ``default_joint``."""
    import scipy.sparse as sp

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

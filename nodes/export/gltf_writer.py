"""Animated, skinned glTF 2.0 binary (GLB) of a rig, its mesh and a take, through ``pygltflib``.

Implements the glTF 2.0 specification (Khronos, §3.7 meshes, §3.8 skins, §3.11 animations) for
the project's rig convention (:mod:`nodes.rig.forward_kinematics`):

* **Nodes**: one per joint, in the rig's joint order, children as in ``parents``; a joint's
  ``translation`` is its rest head minus its parent's (the root's: its rest head), its rest
  ``rotation`` the identity — the rig's rest frames are aligned with the character frame. One
  more node holds the mesh and the skin; the scene's roots are the root joint and that node.
* **Skin**: ``joints`` = the joint nodes; inverse bind matrices = translations by ``-rest_j``
  (the same as ``Rig.inverse_bind``), so the bind pose is the rest pose and LBS in any viewer is
  ``Σ w_j · G_j · B_j⁻¹ · v``, the skin node's linear blend skinning.
* **Mesh**: one triangle primitive: ``POSITION``, ``NORMAL`` (unit; a vertex without faces gets
  +y), ``JOINTS_0`` / ``WEIGHTS_0`` = the 4 largest influences, renormalised in float32 (the
  skin node skins with these same 4), indices.
* **Animation** ``take``: one ``rotation`` channel per joint (glTF's x, y, z, w order; the sign
  of each quaternion kept on the previous frame's hemisphere, so interpolation takes the short
  way) and a ``translation`` channel on the root (rest head + ``root_translation``), ``LINEAR``,
  one keyframe per pose at its own time (stamp − first stamp, seconds): the original timing,
  gaps included. ``asset.extras.depthpuppet.start_stamp`` is the first pose's stamp (epoch s).

Units metres, +y up (glTF's own convention). A ``.gltf`` path gets the JSON form with the buffer
embedded (base64), any other the binary GLB. The file is written to a temporary name and renamed,
so a reader never sees half a GLB and a crash keeps the previous one.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pygltflib as gl

__all__ = ["write_glb", "continuous_quaternions", "skin_attributes", "unit_normals"]

_FLOAT = gl.FLOAT
_ARRAY, _ELEMENTS = gl.ARRAY_BUFFER, gl.ELEMENT_ARRAY_BUFFER


def continuous_quaternions(q: np.ndarray) -> np.ndarray:
    """(T, J, 4) quaternions with each frame's sign flipped onto the previous frame's hemisphere.

    Flipping frame t by c_t = c_{t-1} · sign(q_t · q_{t-1}) makes every consecutive dot product
    non-negative: one cumulative product, no loop over frames."""
    q = np.array(q, dtype=np.float64)
    if len(q) < 2:
        return q
    step = np.where(np.einsum("tjk,tjk->tj", q[1:], q[:-1]) < 0, -1.0, 1.0)
    c = np.concatenate([np.ones((1, q.shape[1])), np.cumprod(step, axis=0)])
    return q * c[..., None]


def skin_attributes(indices: np.ndarray, weights: np.ndarray, n_joints: int) -> tuple[np.ndarray, np.ndarray]:
    """(V, 4) joint indices (uint8/uint16) and float32 weights summing to 1 in float32.

    Unused slots (weight 0) point at joint 0; a vertex without any weight goes fully to joint 0."""
    idx = np.asarray(indices, dtype=np.int64)
    w = np.asarray(weights, dtype=np.float64).copy()
    if idx.shape != w.shape or idx.ndim != 2 or idx.shape[1] > 4:
        raise ValueError(f"expected (V, ≤4) indices and weights, got {idx.shape} and {w.shape}")
    if idx.shape[1] < 4:
        pad = 4 - idx.shape[1]
        idx = np.pad(idx, ((0, 0), (0, pad)))
        w = np.pad(w, ((0, 0), (0, pad)))
    w[w < 0] = 0.0
    if idx.min(initial=0) < 0 or idx.max(initial=0) >= n_joints:
        raise ValueError(f"joint indices outside [0, {n_joints})")
    total = w.sum(axis=1)
    empty = total <= 0
    w[empty] = [1.0, 0.0, 0.0, 0.0]
    idx[empty] = 0
    w /= w.sum(axis=1, keepdims=True)
    w32 = w.astype(np.float32)
    rows = np.arange(len(w32))
    top = np.argmax(w32, axis=1)
    w32[rows, top] += np.float32(1.0) - w32.sum(axis=1, dtype=np.float32)
    idx[w32 == 0] = 0
    dtype = np.uint8 if n_joints <= 256 else np.uint16
    return idx.astype(dtype), w32


def unit_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(V, 3) float32 unit area-weighted vertex normals (+y for vertices no face uses)."""
    import trimesh
    n = np.array(trimesh.Trimesh(vertices, faces, process=False).vertex_normals, dtype=np.float64)
    length = np.linalg.norm(n, axis=1)
    bad = ~(length > 1e-12)
    n[bad] = [0.0, 1.0, 0.0]
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return n.astype(np.float32)


class _Blob:
    """The GLB binary chunk: 4-byte aligned buffer views and their accessors."""

    def __init__(self, doc: gl.GLTF2) -> None:
        self.doc = doc
        self.parts: list[bytes] = []
        self.length = 0

    def add(self, array: np.ndarray, component: int, kind: str, target: int | None = None,
            minmax: bool = False) -> int:
        data = np.ascontiguousarray(array).tobytes()
        view = gl.BufferView(buffer=0, byteOffset=self.length, byteLength=len(data), target=target)
        self.doc.bufferViews.append(view)
        self.parts.append(data)
        self.length += len(data)
        if self.length % 4:
            pad = 4 - self.length % 4
            self.parts.append(b"\0" * pad)
            self.length += pad
        flat = np.asarray(array).reshape(len(array), -1)
        acc = gl.Accessor(bufferView=len(self.doc.bufferViews) - 1, componentType=component,
                          count=len(array), type=kind)
        if minmax:
            acc.min = [float(v) for v in flat.min(axis=0)]
            acc.max = [float(v) for v in flat.max(axis=0)]
        self.doc.accessors.append(acc)
        return len(self.doc.accessors) - 1

    def bytes(self) -> bytes:
        return b"".join(self.parts)


def write_glb(path: str | Path, *, joint_names, parents, rest_positions, times, rotations,
              root_translations, vertices=None, faces=None, joint_indices=None, joint_weights=None,
              normals=None, name: str = "character") -> Path:
    """Write the GLB (see the module doc). ``times`` (T,) seconds, strictly increasing;
    ``rotations`` (T, J, 4) local w,x,y,z; ``root_translations`` (T, 3) metres. The mesh
    arguments are optional (a skeleton-only rig gives a GLB with the animated joints only)."""
    parents = np.asarray(parents, dtype=np.int64)
    rest = np.asarray(rest_positions, dtype=np.float64)
    J = len(parents)
    times = np.asarray(times, dtype=np.float64)
    q = np.asarray(rotations, dtype=np.float64)
    tr = np.asarray(root_translations, dtype=np.float64)
    T = len(times)
    if q.shape != (T, J, 4) or tr.shape != (T, 3):
        raise ValueError(f"expected ({T}, {J}, 4) rotations and ({T}, 3) root translations, got {q.shape}, {tr.shape}")
    if T == 0:
        raise ValueError("no frames to write")
    rel = (times - times[0]).astype(np.float32)     # stamps are epoch seconds: float32 only relative
    if T > 1 and not (np.diff(rel) > 0).all():
        raise ValueError("keyframe times must increase strictly (in float32)")
    root = int(np.flatnonzero(parents < 0)[0])

    # the clip's keyframes are relative: keep the first stamp, to line the take up with other recordings
    doc = gl.GLTF2(asset=gl.Asset(version="2.0", generator="depthpuppet export (pygltflib)",
                                  extras={"depthpuppet": {"rig": name, "start_stamp": float(times[0]),
                                                          "frames": int(T)}}))
    doc.scene = 0
    blob = _Blob(doc)
    for j in range(J):
        p = int(parents[j])
        offset = rest[j] if p < 0 else rest[j] - rest[p]
        node = gl.Node(name=str(joint_names[j]), translation=[float(v) for v in offset])
        kids = [int(c) for c in np.flatnonzero(parents == j)]
        if kids:
            node.children = kids
        doc.nodes.append(node)
    scene_nodes = [root]

    if vertices is not None:
        V = np.asarray(vertices, dtype=np.float32)
        F = np.asarray(faces, dtype=np.int64)
        if F.size and (F.min() < 0 or F.max() >= len(V)):
            raise ValueError(f"faces: vertex indices outside [0, {len(V)})")
        N = unit_normals(V, F) if normals is None else np.asarray(normals, dtype=np.float32)
        jidx, jw = skin_attributes(joint_indices, joint_weights, J)
        ibm = np.tile(np.eye(4, dtype=np.float32), (J, 1, 1))
        ibm[:, :3, 3] = -rest
        index_type, index_dtype = ((gl.UNSIGNED_SHORT, np.uint16) if len(V) <= 65535
                                   else (gl.UNSIGNED_INT, np.uint32))
        attrs = gl.Attributes(
            POSITION=blob.add(V, _FLOAT, gl.VEC3, _ARRAY, minmax=True),
            NORMAL=blob.add(N, _FLOAT, gl.VEC3, _ARRAY),
            JOINTS_0=blob.add(jidx, gl.UNSIGNED_BYTE if jidx.dtype == np.uint8 else gl.UNSIGNED_SHORT,
                              gl.VEC4, _ARRAY),
            WEIGHTS_0=blob.add(jw, _FLOAT, gl.VEC4, _ARRAY))
        indices = blob.add(F.reshape(-1).astype(index_dtype), index_type, gl.SCALAR, _ELEMENTS)
        doc.meshes.append(gl.Mesh(name=name, primitives=[gl.Primitive(attributes=attrs, indices=indices,
                                                                      mode=gl.TRIANGLES)]))
        # column-major, as glTF stores matrices
        ibm_acc = blob.add(np.ascontiguousarray(ibm.transpose(0, 2, 1)), _FLOAT, gl.MAT4)
        doc.skins.append(gl.Skin(name=f"{name}_skin", joints=list(range(J)), skeleton=root,
                                 inverseBindMatrices=ibm_acc))
        doc.nodes.append(gl.Node(name=name, mesh=0, skin=0))
        scene_nodes.append(len(doc.nodes) - 1)
    doc.scenes.append(gl.Scene(name=name, nodes=scene_nodes))

    t_acc = blob.add(rel, _FLOAT, gl.SCALAR, minmax=True)
    qc = continuous_quaternions(q)
    q_xyzw = qc[..., [1, 2, 3, 0]]
    q_xyzw /= np.linalg.norm(q_xyzw, axis=-1, keepdims=True)
    samplers, channels = [], []
    for j in range(J):
        out = blob.add(q_xyzw[:, j].astype(np.float32), _FLOAT, gl.VEC4)
        samplers.append(gl.AnimationSampler(input=t_acc, output=out, interpolation="LINEAR"))
        channels.append(gl.AnimationChannel(sampler=len(samplers) - 1,
                                            target=gl.AnimationChannelTarget(node=j, path="rotation")))
    out = blob.add((rest[root] + tr).astype(np.float32), _FLOAT, gl.VEC3)
    samplers.append(gl.AnimationSampler(input=t_acc, output=out, interpolation="LINEAR"))
    channels.append(gl.AnimationChannel(sampler=len(samplers) - 1,
                                        target=gl.AnimationChannelTarget(node=root, path="translation")))
    doc.animations.append(gl.Animation(name="take", samplers=samplers, channels=channels))

    data = blob.bytes()
    doc.buffers.append(gl.Buffer(byteLength=len(data)))
    doc.set_binary_blob(data)
    path = Path(path)
    tmp = path.parent / f".{path.name}.{os.getpid()}.tmp"   # same folder: the rename is atomic
    try:
        if path.suffix.lower() == ".gltf":     # JSON glTF, the buffer embedded as a data URI
            doc.convert_buffers(gl.BufferFormat.DATAURI)
            doc.save_json(str(tmp))
        else:
            doc.save_binary(str(tmp))
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path

"""The project's one glTF 2.0 reader: skinned characters from ``.glb`` and ``.gltf`` files.

Implements the parts of the Khronos glTF 2.0 specification a character needs:

* containers: ``.glb`` (12-byte header, a JSON chunk and a BIN chunk, §4.4) and ``.gltf`` (JSON)
  with buffers embedded as ``data:`` URIs (base64) or in external files next to it (§3.6.1);
* accessors over buffer views (``byteStride``, ``normalized`` integers, sparse accessors,
  accessors without a buffer view = zeros; §3.6.2);
* node transforms (``matrix`` column-major, or ``T · R · S``; §3.5.2);
* skins (§3.7.3): a skinned vertex is ``Σ w_j · G_j · IBM_j · v`` with ``G_j`` the joint node's
  global transform. The *bind pose* places joint ``j`` at ``M · IBM_j⁻¹`` with ``M`` the skin's
  mesh-to-scene transform, and leaves the mesh's ``POSITION`` where it is (times ``M``). The
  node pose stored in the file may be another pose (an animation frame); it is only used for
  ``M`` (``G_j · IBM_j``, the same for every joint when the file is in its bind pose, else the
  world transform of the skeleton's non-joint parent) and for meshes rigidly attached to joints.

:func:`load_skinned` merges every skinned mesh of the file (all primitives, file order) in the bind
pose, plus meshes that are children of joint nodes (rigid, weight 1 on that joint), over the
union of the skins' joints.

Why not pygltflib: its dataclasses-json decoding takes 46 s (136 s under load) for Quaternius'
Witch — 2,797 accessors, most of them animation channels — and 1.2 s just to import; this reader
takes 0.2 s for the same file. trimesh's glTF loader drops skins and inverse bind matrices.
Every malformed-file problem raises :class:`~nodes.errors.UserError` naming the file.
"""

from __future__ import annotations

import base64
import binascii
import json
import struct
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import unquote

import numpy as np
import scipy.sparse as sp

from nodes.errors import UserError

__all__ = ["GltfFile", "SkinnedModel", "read_gltf", "load_skinned"]

_COMPONENT = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
_TRIANGLES, _STRIP, _FAN = 4, 5, 6


class GltfFile:
    """A parsed glTF document with its buffers: accessors as numpy arrays, node matrices."""

    def __init__(self, path: Path, doc: dict, buffers: list[bytes]):
        self.path, self.doc, self.buffers = path, doc, buffers
        self.nodes: list[dict] = doc.get("nodes", [])
        self.parent = {c: i for i, n in enumerate(self.nodes) for c in n.get("children", [])}
        self._world: np.ndarray | None = None

    def error(self, what: str) -> UserError:
        return UserError(f"{self.path}: {what}")

    def accessor(self, index: int) -> np.ndarray:
        """Accessor ``index`` as a (count, width) array (floats for normalized integers)."""
        try:
            acc = self.doc["accessors"][index]
            dtype = np.dtype(_COMPONENT[acc["componentType"]])
            width = _WIDTH[acc["type"]]
            count = int(acc["count"])
        except (KeyError, IndexError, TypeError):
            raise self.error(f"field 'accessors[{index}]': expected an accessor with componentType, type, count") from None
        if "bufferView" in acc:
            data = self._view_rows(index, acc, dtype, width, count)
        else:
            data = np.zeros((count, width), dtype=dtype)
        sparse = acc.get("sparse")
        if sparse:
            data = data.copy()
            k = int(sparse["count"])
            ii = self._raw(sparse["indices"], np.dtype(_COMPONENT[sparse["indices"]["componentType"]]), k, 1, index)
            vals = self._raw(sparse["values"], dtype, k, width, index)
            data[ii.ravel().astype(np.int64)] = vals
        if acc.get("normalized") and dtype.kind in "iu":
            info = np.iinfo(dtype)
            data = np.maximum(data.astype(np.float64) / info.max, -1.0)
        return data

    def _raw(self, spec: dict, dtype, count: int, width: int, index: int) -> np.ndarray:
        view = self.doc["bufferViews"][spec["bufferView"]]
        buf = self._buffer(view["buffer"])
        start = view.get("byteOffset", 0) + spec.get("byteOffset", 0)
        n = count * width * dtype.itemsize
        if start + n > len(buf):
            raise self.error(f"accessor {index}: sparse data runs past the end of buffer {view['buffer']} (truncated file?)")
        return np.frombuffer(buf, dtype=dtype, count=count * width, offset=start).reshape(count, width)

    def _view_rows(self, index: int, acc: dict, dtype, width: int, count: int) -> np.ndarray:
        try:
            view = self.doc["bufferViews"][acc["bufferView"]]
        except (KeyError, IndexError, TypeError):
            raise self.error(f"accessor {index}: field 'bufferView': no buffer view {acc.get('bufferView')}") from None
        buf = self._buffer(view.get("buffer", 0))
        start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
        item = dtype.itemsize * width
        stride = view.get("byteStride") or item
        need = start + (stride * (count - 1) + item if count else 0)
        if need > len(buf) or need > view.get("byteOffset", 0) + view.get("byteLength", len(buf)) + 0:
            raise self.error(f"accessor {index}: needs bytes up to {need} of buffer {view.get('buffer', 0)}, "
                             f"which has {len(buf)} (truncated file or wrong bufferView)")
        if count == 0:
            return np.zeros((0, width), dtype=dtype)
        raw = np.frombuffer(buf, dtype=np.uint8, count=need - start, offset=start)
        rows = np.lib.stride_tricks.as_strided(raw, shape=(count, item), strides=(stride, 1))
        return np.ascontiguousarray(rows).view(dtype).reshape(count, width)

    def _buffer(self, i: int) -> bytes:
        if not 0 <= i < len(self.buffers):
            raise self.error(f"field 'buffers[{i}]': no such buffer")
        return self.buffers[i]

    # nodes -----------------------------------------------------------------------------------
    def local_matrix(self, i: int) -> np.ndarray:
        n = self.nodes[i]
        if "matrix" in n:
            return np.asarray(n["matrix"], dtype=np.float64).reshape(4, 4).T     # column-major
        from scipy.spatial.transform import Rotation
        m = np.eye(4)
        q = np.asarray(n.get("rotation", [0, 0, 0, 1]), dtype=np.float64)        # x, y, z, w
        m[:3, :3] = Rotation.from_quat(q / (np.linalg.norm(q) or 1.0)).as_matrix() * np.asarray(n.get("scale", [1, 1, 1]), float)
        m[:3, 3] = n.get("translation", [0, 0, 0])
        return m

    @property
    def world(self) -> np.ndarray:
        """(N,4,4) world matrix of every node in the file's node pose."""
        if self._world is None:
            try:
                W = np.full((len(self.nodes), 4, 4), np.nan)
                for start in range(len(self.nodes)):
                    chain, i = [], start
                    while i is not None and np.isnan(W[i, 0, 0]):
                        chain.append(i)
                        i = self.parent.get(i)
                        if len(chain) > len(self.nodes):
                            raise self.error("field 'nodes': the node hierarchy has a cycle")
                    base = np.eye(4) if i is None else W[i]
                    for k in reversed(chain):
                        base = base @ self.local_matrix(k)
                        W[k] = base
            except (KeyError, TypeError, ValueError) as e:
                raise self.error(f"field 'nodes': expected matrix or translation/rotation/scale ({e})") from None
            self._world = W
        return self._world

    def name(self, i: int) -> str:
        return self.nodes[i].get("name") or f"node{i}"


def read_gltf(path: str | Path) -> GltfFile:
    """Parse a ``.glb`` or ``.gltf`` file and load its buffers."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise UserError(f"{path}: cannot read glTF file ({exc.strerror})") from None
    glb_chunk = None
    if raw[:4] == b"glTF":
        if len(raw) < 20:
            raise UserError(f"{path}: truncated binary glTF ({len(raw)} bytes, no chunk)")
        version, total = struct.unpack_from("<II", raw, 4)
        if version != 2:
            raise UserError(f"{path}: expected glTF version 2, got {version}")
        if total > len(raw):
            raise UserError(f"{path}: truncated binary glTF: the header says {total} bytes, the file has {len(raw)}")
        offset, doc = 12, None
        while offset + 8 <= total:
            length, kind = struct.unpack_from("<II", raw, offset)
            body = raw[offset + 8: offset + 8 + length]
            if len(body) < length:
                raise UserError(f"{path}: truncated binary glTF: chunk at byte {offset} is cut short")
            if kind == 0x4E4F534A:
                doc = _json(path, body)
            elif kind == 0x004E4942 and glb_chunk is None:
                glb_chunk = body
            offset += 8 + ((length + 3) & ~3)
        if doc is None:
            raise UserError(f"{path}: binary glTF without a JSON chunk")
    else:
        doc = _json(path, raw)
    if not isinstance(doc, dict) or str(doc.get("asset", {}).get("version", "2")).split(".")[0] != "2":
        raise UserError(f"{path}: expected a glTF 2.0 document (field 'asset.version': 2.0)")
    buffers = []
    for i, b in enumerate(doc.get("buffers", [])):
        uri = b.get("uri")
        if uri is None:
            if glb_chunk is None:
                raise UserError(f"{path}: field 'buffers[{i}]': no uri and no binary chunk (a .gltf needs its buffers)")
            data = glb_chunk
        elif uri.startswith("data:"):
            try:
                data = base64.b64decode(uri.split(",", 1)[1], validate=False)
            except (IndexError, binascii.Error, ValueError):
                raise UserError(f"{path}: field 'buffers[{i}].uri': expected a base64 data URI") from None
        else:
            ext = path.parent / unquote(uri)
            try:
                data = ext.read_bytes()
            except OSError:
                raise UserError(f"{path}: field 'buffers[{i}].uri': missing buffer file {ext}") from None
        if len(data) < b.get("byteLength", 0):
            raise UserError(f"{path}: buffer {i} has {len(data)} of its {b['byteLength']} bytes (truncated file?)")
        buffers.append(data)
    return GltfFile(path, doc, buffers)


def _json(path: Path, text: bytes):
    try:
        return json.loads(text)
    except (ValueError, UnicodeDecodeError) as e:
        raise UserError(f"{path}: not a glTF file: invalid JSON ({e}) — truncated or not .gltf/.glb") from None


@dataclass
class SkinnedModel:
    """Every skinned mesh of a glTF file merged in the bind pose (scene frame, file units)."""

    path: Path
    vertices: np.ndarray                # (V,3) float64
    faces: np.ndarray                   # (F,3) int64
    joint_names: list[str]              # union of the skins' joints (node names)
    joint_parents: np.ndarray           # (J,) nearest ancestor that is a joint, -1 if none
    joint_bind: np.ndarray              # (J,4,4) joint frames in the bind pose, scene frame
    weights: sp.csr_matrix              # (V,J), rows as stored (not renormalised)
    pieces: list[tuple[str, int, int]] = field(default_factory=list)   # (mesh name, first vertex, count)
    rigid: list[str] = field(default_factory=list)   # meshes attached rigidly to a joint node

    @property
    def joint_heads(self) -> np.ndarray:
        return self.joint_bind[:, :3, 3]

    def parent_names(self) -> dict[str, str | None]:
        return {n: (None if p < 0 else self.joint_names[p]) for n, p in zip(self.joint_names, self.joint_parents)}


def _triangles(g: GltfFile, prim: dict, n_vertices: int, where: str) -> np.ndarray:
    mode = prim.get("mode", _TRIANGLES)
    idx = g.accessor(prim["indices"]).ravel().astype(np.int64) if "indices" in prim else np.arange(n_vertices)
    if mode == _TRIANGLES:
        tris = idx[: len(idx) // 3 * 3].reshape(-1, 3)
    elif mode == _STRIP:
        k = np.arange(len(idx) - 2)
        tris = np.stack([idx[k], idx[k + 1 + (k % 2)], idx[k + 2 - (k % 2)]], 1)
    elif mode == _FAN:
        k = np.arange(1, len(idx) - 1)
        tris = np.stack([np.full(len(k), idx[0]), idx[k], idx[k + 1]], 1)
    else:
        return np.zeros((0, 3), np.int64)     # points and lines are no surface
    if tris.size and (tris.min() < 0 or tris.max() >= n_vertices):
        raise g.error(f"{where}: indices: expected vertex indices below {n_vertices}")
    return tris


def load_skinned(path: str | Path) -> SkinnedModel:
    """All skinned meshes of a glTF file in the bind pose (see the module docstring)."""
    g = read_gltf(path)
    doc = g.doc
    skins = doc.get("skins") or []
    if not skins:
        raise g.error("field 'skins': expected a skinned mesh (the file has no skin; "
                      "import it as a bare mesh with `depthpuppet rig import FILE --embed`)")
    try:
        joint_nodes: list[int] = []
        for s in skins:
            joint_nodes += [j for j in s["joints"] if j not in joint_nodes]
        col = {n: k for k, n in enumerate(joint_nodes)}
        world = g.world
        bind = np.empty((len(joint_nodes), 4, 4))
        have = np.zeros(len(joint_nodes), dtype=bool)
        skin_M = []
        for si, s in enumerate(skins):
            js = s["joints"]
            if "inverseBindMatrices" in s:
                ibm = g.accessor(s["inverseBindMatrices"]).reshape(-1, 4, 4).transpose(0, 2, 1).astype(np.float64)
                if len(ibm) < len(js):
                    raise g.error(f"skins[{si}]: {len(ibm)} inverse bind matrices for {len(js)} joints")
            else:
                ibm = np.linalg.inv(world[js])
            M = _mesh_to_scene(g, js, ibm)
            skin_M.append(M)
            for k, j in enumerate(js):
                if not have[col[j]]:
                    bind[col[j]] = M @ np.linalg.inv(ibm[k])
                    have[col[j]] = True
        names = [g.name(j) for j in joint_nodes]
        parents = []
        for j in joint_nodes:
            p = g.parent.get(j)
            while p is not None and p not in col:
                p = g.parent.get(p)
            parents.append(-1 if p is None else col[p])

        verts, faces, rows, cols, vals, pieces, rigid = [], [], [], [], [], [], []
        base = 0
        for ni, node in enumerate(g.nodes):
            if "mesh" not in node:
                continue
            mesh = doc["meshes"][node["mesh"]]
            mname = mesh.get("name") or node.get("name") or f"mesh{node['mesh']}"
            if "skin" in node:
                si = node["skin"]
                js = skins[si]["joints"]
                M, owner = skin_M[si], None
            else:                       # a mesh under a joint node moves rigidly with that joint
                a = g.parent.get(ni)
                while a is not None and a not in col:
                    a = g.parent.get(a)
                if a is None:
                    continue            # scenery, not part of the character
                owner = col[a]
                M = bind[owner] @ np.linalg.inv(world[a]) @ world[ni]
                rigid.append(mname)
            for pk, prim in enumerate(mesh["primitives"]):
                where = f"meshes[{node['mesh']}].primitives[{pk}]"
                attrs = prim["attributes"]
                P = g.accessor(attrs["POSITION"]).astype(np.float64)[:, :3]
                tris = _triangles(g, prim, len(P), where)
                if len(tris) == 0:
                    continue
                P = P @ M[:3, :3].T + M[:3, 3]
                n = len(P)
                if owner is None:
                    if "JOINTS_0" not in attrs or "WEIGHTS_0" not in attrs:
                        raise g.error(f"{where}: a skinned mesh needs JOINTS_0 and WEIGHTS_0")
                    for layer in range(4):
                        jk, wk = f"JOINTS_{layer}", f"WEIGHTS_{layer}"
                        if jk not in attrs:
                            break
                        jl = g.accessor(attrs[jk]).astype(np.int64)
                        wl = g.accessor(attrs[wk]).astype(np.float64)
                        if jl.max(initial=0) >= len(js):
                            raise g.error(f"{where}: {jk} names joint {jl.max()} of a {len(js)}-joint skin")
                        rows.append(np.repeat(np.arange(n) + base, jl.shape[1]))
                        cols.append(np.asarray([col[j] for j in js])[jl.ravel()])
                        vals.append(wl.ravel())
                else:
                    rows.append(np.arange(n) + base)
                    cols.append(np.full(n, owner))
                    vals.append(np.ones(n))
                verts.append(P)
                faces.append(tris + base)
                pieces.append((mname, base, n))
                base += n
    except UserError:
        raise
    except (KeyError, IndexError, TypeError, ValueError, AttributeError, np.linalg.LinAlgError) as e:
        raise g.error(f"expected a glTF 2.0 file with a skinned mesh ({type(e).__name__}: {e})") from None
    if not verts:
        raise g.error("field 'meshes': no skinned triangle mesh (a skin without a mesh that uses it)")
    W = sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(base, len(joint_nodes))).tocsr()
    return SkinnedModel(g.path, np.concatenate(verts), np.concatenate(faces), names,
                        np.asarray(parents, dtype=np.int64), bind, W, pieces, rigid)


def _mesh_to_scene(g: GltfFile, joints: list[int], ibm: np.ndarray) -> np.ndarray:
    """The skin's mesh-to-scene matrix M. In the bind pose ``G_j · IBM_j = M`` for every joint;
    when the file's node pose is another pose they disagree, and M is the world transform of the
    skeleton's non-joint parent (the armature object, e.g. a Z-up → Y-up turn)."""
    Ms = g.world[joints] @ ibm[: len(joints)]
    scale = np.abs(Ms[:, :3, :3]).max() or 1.0
    if np.abs(Ms - Ms[0]).max() <= 1e-4 * max(scale, np.abs(Ms[:, :3, 3]).max()):
        return Ms[0]
    js = set(joints)
    root = next(j for j in joints if g.parent.get(j) not in js)
    p = g.parent.get(root)
    return np.eye(4) if p is None else g.world[p]

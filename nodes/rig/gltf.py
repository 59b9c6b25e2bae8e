"""glTF 2.0 skins: joints, their hierarchy and inverse bind matrices, from a ``.glb`` file.

Implements the parts of the Khronos glTF 2.0 specification a rig needs: the binary container
(12-byte header, a JSON chunk and a BIN chunk), node transforms (``matrix`` or TRS, column-major,
``T · R · S``), accessors over buffer views, and skins (``joints``, ``inverseBindMatrices``). A
skinned vertex is ``Σ w_j · G_j · IBM_j · v`` with ``G_j`` the joint node's global transform
(spec §3.7.3); in the bind pose ``G_j · IBM_j`` is the same matrix ``M`` for every joint, which
places the mesh in the scene (it carries e.g. a Z-up → Y-up root node).

Run ``python -m nodes.rig.gltf ../shared/data/meshes/riggedfigure/RiggedFigure.glb rigs/riggedfigure``
to rebuild the shipped RiggedFigure rig.
"""

from __future__ import annotations

import argparse
import json
import shutil
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from nodes.errors import UserError

_COMPONENT = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


@dataclass(frozen=True)
class GltfSkin:
    joint_names: tuple[str, ...]
    parents: np.ndarray             # (J,) within the skin's joints, -1 for roots
    global_rest: np.ndarray         # (J, 4, 4) joint node global transforms (scene frame)
    inverse_bind: np.ndarray        # (J, 4, 4) as stored
    mesh_positions: np.ndarray      # (V, 3) the skinned primitive's POSITION, mesh space
    mesh_faces: np.ndarray          # (F, 3)
    joints0: np.ndarray             # (V, 4) skin joint indices
    weights0: np.ndarray            # (V, 4)

    @property
    def bind_to_scene(self) -> np.ndarray:
        """M = G_j · IBM_j in the bind pose (the same for every joint of a consistent file)."""
        return self.global_rest[0] @ self.inverse_bind[0]


def read_glb(path: str | Path) -> tuple[dict, bytes]:
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise UserError(f"{path}: cannot read glTF file ({exc.strerror})") from None
    if len(data) < 20 or data[:4] != b"glTF":
        raise UserError(f"{path}: expected a binary glTF (.glb) file starting with 'glTF'")
    version, _ = struct.unpack("<II", data[4:12])
    if version != 2:
        raise UserError(f"{path}: expected glTF version 2, got {version}")
    offset, doc, binary = 12, None, b""
    while offset + 8 <= len(data):
        length, kind = struct.unpack("<II", data[offset:offset + 8])
        chunk = data[offset + 8: offset + 8 + length]
        if kind == 0x4E4F534A:
            doc = json.loads(chunk)
        elif kind == 0x004E4942:
            binary = chunk
        offset += 8 + length
    if doc is None:
        raise UserError(f"{path}: no JSON chunk")
    return doc, binary


def _accessor(doc: dict, binary: bytes, index: int) -> np.ndarray:
    acc = doc["accessors"][index]
    view = doc["bufferViews"][acc["bufferView"]]
    dtype = np.dtype(_COMPONENT[acc["componentType"]])
    width = _WIDTH[acc["type"]]
    start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    stride = view.get("byteStride", 0) or dtype.itemsize * width
    count = acc["count"]
    raw = np.frombuffer(binary, dtype=np.uint8, count=stride * (count - 1) + dtype.itemsize * width, offset=start)
    rows = np.lib.stride_tricks.as_strided(raw, shape=(count, dtype.itemsize * width), strides=(stride, 1))
    return np.ascontiguousarray(rows).view(dtype).reshape(count, width)


def _local_matrix(node: dict) -> np.ndarray:
    if "matrix" in node:
        return np.asarray(node["matrix"], dtype=np.float64).reshape(4, 4).T   # column-major
    m = np.eye(4)
    rot = Rotation.from_quat(node.get("rotation", [0, 0, 0, 1])).as_matrix()      # glTF: x, y, z, w
    m[:3, :3] = rot * np.asarray(node.get("scale", [1, 1, 1]), dtype=np.float64)
    m[:3, 3] = node.get("translation", [0, 0, 0])
    return m


def load_gltf_skin(path: str | Path, skin: int = 0) -> GltfSkin:
    """The ``skin``-th skin of a ``.glb`` file and the mesh primitive it deforms."""
    path = Path(path)
    doc, binary = read_glb(path)
    try:
        nodes = doc["nodes"]
        sk = doc["skins"][skin]
    except (KeyError, IndexError):
        raise UserError(f"{path}: field 'skins[{skin}]': expected a skin") from None
    parent_of = {c: i for i, n in enumerate(nodes) for c in n.get("children", [])}
    glob: dict[int, np.ndarray] = {}

    def world(i: int) -> np.ndarray:
        if i not in glob:
            p = parent_of.get(i)
            glob[i] = (world(p) if p is not None else np.eye(4)) @ _local_matrix(nodes[i])
        return glob[i]

    joints = sk["joints"]
    names = tuple(nodes[j].get("name", f"joint{j}") for j in joints)
    parents = []
    for j in joints:
        p = parent_of.get(j)
        while p is not None and p not in joints:
            p = parent_of.get(p)
        parents.append(-1 if p is None else joints.index(p))
    ibm = _accessor(doc, binary, sk["inverseBindMatrices"]).reshape(-1, 4, 4).transpose(0, 2, 1).astype(np.float64)
    mesh_node = next(i for i, n in enumerate(nodes) if n.get("skin") == skin and "mesh" in n)
    prim = doc["meshes"][nodes[mesh_node]["mesh"]]["primitives"][0]
    attrs = prim["attributes"]
    pos = _accessor(doc, binary, attrs["POSITION"]).astype(np.float64)
    faces = _accessor(doc, binary, prim["indices"]).reshape(-1, 3).astype(np.int64)
    j0 = _accessor(doc, binary, attrs["JOINTS_0"]).astype(np.int64)
    w0 = _accessor(doc, binary, attrs["WEIGHTS_0"]).astype(np.float64)
    return GltfSkin(names, np.array(parents, dtype=np.int64), np.array([world(j) for j in joints]), ibm,
                    pos, faces, j0, w0)


def build_riggedfigure_rig(glb: Path, out: Path) -> Path:
    """Write ``out/rig.yaml`` and ``out/mesh.obj`` (scene frame, metres) for Khronos' RiggedFigure,
    and copy the ``.glb`` (its JOINTS_0 / WEIGHTS_0 are the artist weights, same vertex order)."""
    from .mhskel import write_rig_yaml
    glb, out = Path(glb), Path(out)
    out.mkdir(parents=True, exist_ok=True)
    skin = load_gltf_skin(glb)
    heads = skin.global_rest[:, :3, 3]
    order = np.argsort([_depth(skin.parents, j) for j in range(len(heads))], kind="stable")
    M = skin.bind_to_scene
    verts = skin.mesh_positions @ M[:3, :3].T + M[:3, 3]
    with (out / "mesh.obj").open("w") as fh:
        fh.write("# Khronos glTF sample 'RiggedFigure' (c) 2017 Cesium, CC BY 4.0: skinned mesh in the\n"
                 "# scene frame (Y up), vertex order of RiggedFigure.glb. See ATTRIBUTION.md.\n")
        fh.write("".join(f"v {x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in verts))
        fh.write("".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in skin.mesh_faces))
    shutil.copyfile(glb, out / glb.name)
    names = skin.joint_names
    idx = {n: i for i, n in enumerate(names)}
    up = np.array([0.0, 1.0, 0.0])
    top = verts[:, 1].max()
    tails = {}
    for j, n in enumerate(names):
        kids = [k for k in range(len(names)) if skin.parents[k] == j]
        if kids:
            tails[n] = heads[kids].mean(axis=0)
        elif n.startswith("neck"):
            tails[n] = np.array([heads[j, 0], top, heads[j, 2]])
        else:     # hands and toes: continue the parent bone by a third of its length
            p = skin.parents[j]
            tails[n] = heads[j] + (heads[j] - heads[p]) / 3.0
    # Which way it faces: the toes point forward from the ankles.
    toe = heads[idx["leg_joint_L_5"]] - heads[idx["leg_joint_L_3"]]
    forward = np.array([0.0, 0.0, np.sign(toe[2]) or 1.0])
    # RiggedFigure's torso_joint_3 pivots at the shoulder line: the sensor's TORSO->NECK bone is
    # torso_joint_2 (mid spine to shoulders); torso_joint_3 follows it.
    chest = heads[idx["torso_joint_3"]]
    drive = {"torso_joint_1": ["R_HIP", "L_HIP"], "torso_joint_2": ["TORSO", "NECK"],
             "neck_joint_1": ["NECK", "HEAD"]}
    landmarks: dict = {"HEAD": {"joint": "neck_joint_2", "at": 0.5},
                       "NECK": {"joint": "torso_joint_3", "position": [float(v) for v in chest]},
                       "TORSO": "torso_joint_2"}
    for s in ("L", "R"):
        drive.update({f"arm_joint_{s}_1": [f"{s}_SHOULDER", f"{s}_ELBOW"], f"arm_joint_{s}_2": [f"{s}_ELBOW", f"{s}_HAND"],
                      f"leg_joint_{s}_1": [f"{s}_HIP", f"{s}_KNEE"], f"leg_joint_{s}_2": [f"{s}_KNEE", f"{s}_FOOT"]})
        landmarks.update({f"{s}_SHOULDER": f"arm_joint_{s}_1", f"{s}_ELBOW": f"arm_joint_{s}_2",
                          f"{s}_HAND": f"arm_joint_{s}_3", f"{s}_HIP": f"leg_joint_{s}_1",
                          f"{s}_KNEE": f"leg_joint_{s}_2", f"{s}_FOOT": f"leg_joint_{s}_3"})
    # glTF names L/R from the figure's own side; check against the frame (left = up × forward).
    left = np.cross(up, forward)
    if (heads[idx["arm_joint_L_1"]] - heads[idx["arm_joint_R_1"]]) @ left < 0:
        raise UserError(f"{glb}: arm_joint_L_1 is on the figure's right for forward {forward}")
    write_rig_yaml(out / "rig.yaml", name="riggedfigure",
                   header=["Khronos glTF sample 'RiggedFigure' (c) 2017 Cesium, CC BY 4.0 (see ATTRIBUTION.md).",
                           "Joints and bind pose from its skin. Generated by: python -m nodes.rig.gltf "
                           "../shared/data/meshes/riggedfigure/RiggedFigure.glb rigs/riggedfigure"],
                   joints=[(names[j], None if skin.parents[j] < 0 else names[skin.parents[j]], heads[j], tails[names[j]])
                           for j in order],
                   drive=drive, landmarks=landmarks,
                   extra=["mesh: mesh.obj", f"artist_weights: {{file: {glb.name}, format: gltf}}",
                          "artist_bones:     # rig joint: glTF skin joints (by node name) whose weights it takes"]
                   + [f"  {n}: [{n}]" for n in names],
                   forward="+z" if forward[2] > 0 else "-z")
    (out / "ATTRIBUTION.md").write_text(
        "# RiggedFigure\n\n"
        "`RiggedFigure.glb` and the mesh derived from it (`mesh.obj`: the same vertices placed in the\n"
        "scene frame) are the Khronos glTF sample model \"RiggedFigure\",\n"
        "© 2017 Cesium, licensed under CC BY 4.0 International\n"
        "(https://creativecommons.org/licenses/by/4.0/legalcode).\n"
        "Source: KhronosGroup/glTF-Sample-Assets, Models/RiggedFigure. Changes: mesh exported to OBJ in\n"
        "the scene frame; joints converted to depthpuppet's rig format (`rig.yaml`).\n")
    return out / "rig.yaml"


def _depth(parents, j) -> int:
    d = 0
    while parents[j] >= 0:
        j = parents[j]
        d += 1
    return d


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="Build a rig folder from Khronos' RiggedFigure .glb")
    ap.add_argument("glb", type=Path)
    ap.add_argument("out", type=Path)
    args = ap.parse_args(argv)
    print(build_riggedfigure_rig(args.glb, args.out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

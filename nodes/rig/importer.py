"""``rig import``: a user's character file → a rig folder (``rig.yaml``, mesh, artist weights).

* glTF (``.glb``/``.gltf``): every skinned mesh merged in the bind pose (:mod:`nodes.rig.gltf`),
  bones mapped to the 19-joint humanoid by name and structure (:mod:`nodes.rig.bone_map`), the
  character's own weights kept as ``artist`` weights (the file is copied; every source bone is
  listed under the rig joint that takes its weights: its own or its nearest mapped ancestor's);
* a MakeHuman ``base.obj`` with its ``.mhskel`` beside it: the MakeHuman route
  (:mod:`nodes.rig.mhskel`);
* any other mesh (``.obj``/``.ply``/``.stl``/``.off``, or ``--embed``): the skeleton is embedded
  (:mod:`nodes.rig.embedding`); bone-heat weights only.

Units and up axis are detected (glTF: metres, +Y by the spec; meshes: the unit that makes a
human 1–2.5 m tall) and overridable; the mesh and the joints always share them. The forward
direction comes from the feet. Heat weights (and artist weights) are built into the cache at
the end, so ``depthpuppet launch launch/demo.yaml rig:=OUT/rig.yaml`` starts at once.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from nodes.errors import UserError

from .bone_map import RIG_JOINTS, RIG_PARENT, map_bones
from .embedding import detect_forward, embed_skeleton
from .format import AXES, UNITS
from .humanoid import humanoid_landmarks
from .mhskel import NITE_DRIVE, write_rig_yaml

__all__ = ["import_character", "ImportResult"]

MESH_SUFFIXES = (".obj", ".ply", ".stl", ".off")
HUMAN_M = (1.0, 2.6)          # plausible heights of a humanoid character (with hat), metres
UNIT_GUESSES = ("m", "dm", "cm", "mm")


@dataclass
class ImportResult:
    rig_file: Path
    source: Path
    kind: str                                   # "gltf" | "makehuman" | "embedded"
    mapping: dict[str, str] = field(default_factory=dict)     # rig joint -> source bone
    followers: dict[str, list[str]] = field(default_factory=dict)
    unmapped: list[str] = field(default_factory=list)
    units: str = "m"
    up: str = "+y"
    forward: str = "+z"
    height_m: float = 0.0
    notes: list[str] = field(default_factory=list)


def _axis_name(v: np.ndarray) -> str | list[float]:
    for k, a in AXES.items():
        if np.allclose(v, a, atol=1e-6):
            return k
    return [round(float(x), 5) for x in v]


def _parse_axis(value, what: str) -> np.ndarray:
    if value is None:
        return None
    if value in AXES:
        return np.array(AXES[value], dtype=np.float64)
    raise UserError(f"--{what}: expected one of {', '.join(AXES)}, got {value!r}")


def _guess_units(height: float, path: Path, given: str | None, allow_any: bool = False) -> str:
    if given is not None:
        if given not in UNITS:
            raise UserError(f"--units: expected one of {', '.join(UNITS)}, got {given!r}")
        return given
    for u in UNIT_GUESSES:
        if HUMAN_M[0] <= height * UNITS[u] <= HUMAN_M[1]:
            return u
    if allow_any:              # a mesh normalised to a box (Pinocchio's test.obj): call it 1.75 m tall
        return f"{1.75 / height:.6g}"
    raise UserError(f"{path}: mismatched units: the character is {height:.4g} units tall, which is no human "
                    f"height in {', '.join(UNIT_GUESSES)}; give --units")


def _copy_licences(src: Path, out: Path) -> list[str]:
    copied = []
    for f in sorted(src.parent.iterdir()):
        if f.is_file() and f.name.upper().startswith(("LICENSE", "LICENCE", "ATTRIBUTION", "COPYING", "URLS", "README")):
            dst = out / (f.name if f.name.upper() != "README.MD" else "SOURCE_README.md")
            if f.resolve() != dst.resolve():
                shutil.copyfile(f, dst)
            copied.append(dst.name)
    return copied


def _write_obj(path: Path, V: np.ndarray, F: np.ndarray, header: list[str]) -> None:
    with path.open("w") as fh:
        fh.write("".join(f"# {h}\n" for h in header))
        fh.write("".join(f"v {x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in V))
        fh.write("".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in F))


def _rig_parent(j: str, present: set[str]) -> str | None:
    p = RIG_PARENT[j]
    while p is not None and p not in present:
        p = RIG_PARENT[p]
    return p


def _write_rig(out: Path, name: str, header: list[str], joints: dict[str, tuple[np.ndarray, np.ndarray]],
               extra: list[str], up: np.ndarray, forward: np.ndarray, units: str = "m") -> Path:
    present = set(joints)
    order = [j for j in RIG_JOINTS if j in present]
    drive = {j: b for j, b in NITE_DRIVE.items() if j in present}
    if "spine" not in present:
        drive.pop("spine", None)
    heads = {j: h for j, (h, _) in joints.items()}
    rows = [(j, _rig_parent(j, present), joints[j][0], joints[j][1]) for j in order]
    path = out / "rig.yaml"
    write_rig_yaml(path, name=name, header=header, joints=rows, drive=drive,
                   landmarks=humanoid_landmarks(heads), extra=extra,
                   up=_axis_name(up) if isinstance(_axis_name(up), str) else str(_axis_name(up)),
                   forward=_axis_name(forward) if isinstance(_axis_name(forward), str) else str(_axis_name(forward)),
                   units=units)
    return path


def import_character(src: str | Path, out: str | Path, *, name: str | None = None, units: str | None = None,
                     up: str | None = None, forward: str | None = None, bones: dict[str, str] | None = None,
                     embed: bool = False, build: bool = True, progress=None) -> ImportResult:
    """Import ``src`` into the rig folder ``out`` (created); see the module docstring."""
    src, out = Path(src), Path(out)
    if not src.is_file():
        raise UserError(f"{src}: character file not found")
    name = name or out.name
    suffix = src.suffix.lower()
    out.mkdir(parents=True, exist_ok=True)
    if suffix in (".glb", ".gltf") and not embed:
        result = _import_gltf(src, out, name, units, _parse_axis(up, "up"), _parse_axis(forward, "forward"), bones or {})
    elif suffix == ".obj" and not embed and list(src.parent.glob("*.mhskel")) and list(src.parent.glob("*.mhw")):
        from .mhskel import build_makehuman_rig
        rig_file = build_makehuman_rig(src.parent, out, name=name)
        result = ImportResult(rig_file, src, "makehuman", units="m", height_m=0.0,
                              notes=["MakeHuman base mesh: skeleton from default.mhskel, weights from default_weights.mhw"])
    elif suffix in MESH_SUFFIXES or embed:
        result = _import_bare(src, out, name, units, _parse_axis(up, "up"), _parse_axis(forward, "forward"))
    else:
        raise UserError(f"{src}: expected a .glb, .gltf or mesh file ({', '.join(MESH_SUFFIXES)}); "
                        f"FBX: export glTF from your tool (Blender: File > Export > glTF 2.0)")
    if build:
        from nodes.rig import load_rig
        from nodes.skin.rig_weights import rig_weights
        rig = load_rig(result.rig_file)
        rig_weights(rig, "heat", force=True, progress=progress)
        if rig.artist_weights is not None:
            rig_weights(rig, "artist", force=True)
    return result


# ----------------------------------------------------------------------------------- glTF

def _import_gltf(src: Path, out: Path, name: str, units: str | None, up, forward, overrides) -> ImportResult:
    from .gltf import load_skinned
    m = load_skinned(src)
    up = np.array([0.0, 1.0, 0.0]) if up is None else up
    V = m.vertices
    h = V @ up
    height = float(np.ptp(h))
    u = _guess_units(height, src, units)
    scale = _unit_scale(u)
    heads = m.joint_heads
    used = np.asarray((m.weights != 0).sum(0)).ravel() > 0
    sk = heads[used] if used.any() else heads
    ratio = np.ptp(sk @ up) / max(height, 1e-12)
    if not 0.3 <= ratio <= 1.5:
        raise UserError(f"{src}: mismatched units: the skeleton's weighted joints span {ratio:.3g} × the mesh's "
                        f"height (expected about 0.6-1.0); check the exporter's scale settings")
    found, problems = map_bones(m.joint_names, m.joint_parents, heads, up, overrides=overrides)
    if problems:
        raise UserError(f"{src}: not a humanoid skeleton: no bone for {', '.join(problems)} among "
                        f"{len(m.joint_names)} bones ({', '.join(m.joint_names[:6])}{' …' if len(m.joint_names) > 6 else ''}); "
                        f"name them with --bone JOINT=BONE")
    if forward is None:
        forward = detect_forward(V, up, heads[[found["foot.L"], found["foot.R"]]], F=m.faces, name=str(src))
    left = np.cross(up, forward)
    notes = []
    lat = (heads[found["upperarm.L"]] - heads[found["upperarm.R"]]) @ left
    if lat < 0:                # names from the viewer's side: the position decides
        notes.append("bones named L lie on the character's right (names from the viewer's side): sides swapped")
        for r in ("clavicle", "upperarm", "lowerarm", "hand", "upperleg", "lowerleg", "foot"):
            a, b = found.get(f"{r}.L"), found.get(f"{r}.R")
            for s, v in (("L", b), ("R", a)):
                if v is None:
                    found.pop(f"{r}.{s}", None)
                else:
                    found[f"{r}.{s}"] = v
    # the rig in the canonical frame (x = the character's left, y = up, z = forward): every
    # imported character faces the viewer's camera the same way; vertex order is unchanged
    frame = np.stack([left, up, forward])
    P = (V @ frame.T) * scale
    J = (heads @ frame.T) * scale
    if not np.allclose(frame, np.eye(3)):
        notes.append(f"turned into the canonical frame (up +y, forward +z) from up {_axis_name(up)}, forward {_axis_name(forward)}")
    up, forward = np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0])
    joints = _gltf_joints(found, m, J, P, up, forward)
    # every source bone follows its nearest mapped ancestor (or itself); the rest go to the hips
    owner_of = {b: j for j, b in found.items()}
    followers: dict[str, list[str]] = {j: [] for j in joints}
    unmapped = []
    for i, bn in enumerate(m.joint_names):
        k = i
        while k >= 0 and k not in owner_of:
            k = int(m.joint_parents[k])
        if k >= 0:
            followers[owner_of[k]].append(bn)
        else:
            followers["hips"].append(bn)
            unmapped.append(bn)
    copied = [src.name]
    if src.resolve() != (out / src.name).resolve():
        shutil.copyfile(src, out / src.name)
    for b in _gltf_external(src):
        shutil.copyfile(src.parent / b, out / b)
        copied.append(b)
    licences = _copy_licences(src, out)
    _write_obj(out / "mesh.obj", P, m.faces,
               [f"{src.name}: every skinned mesh in the bind pose, metres, scene frame; vertex order of "
                f"the glTF reader (nodes.rig.gltf.load_skinned), so {src.name}'s weights apply. "
                f"See {', '.join(licences) or 'the source'} for the licence."])
    mapping_lines = [f"#   {j:<12} <- {m.joint_names[b]}" for j, b in sorted(found.items(), key=lambda kv: RIG_JOINTS.index(kv[0]))]
    header = [f"Imported from {src.name} by `depthpuppet rig import` ({len(m.joint_names)} bones -> {len(joints)} joints).",
              "Bone map (rig joint <- source bone; override with `rig import --bone JOINT=BONE`, or edit",
              "artist_bones below: a source bone's weights go to the rig joint that lists it):"]
    rig_file = _write_rig(out, name, header, joints,
                          ["mesh: mesh.obj", f"artist_weights: {{file: {src.name}, format: gltf}}",
                           "artist_bones:     # rig joint: source bones whose artist weights it takes (they follow it)"]
                          + [f"  {j}: [{', '.join(_yaml_name(b) for b in bl)}]" for j, bl in followers.items() if bl],
                          up, forward)
    text = rig_file.read_text().splitlines()
    k = len(header)
    rig_file.write_text("\n".join(text[:k] + mapping_lines + text[k:]) + "\n")
    return ImportResult(rig_file, src, "gltf", {j: m.joint_names[b] for j, b in found.items()}, followers, unmapped,
                        u, str(_axis_name(up)), str(_axis_name(forward)), float(np.ptp(P @ up)), notes)


def _yaml_name(b: str) -> str:
    return b if all(c.isalnum() or c in "._-" for c in b) and not b[0].isdigit() else '"' + b.replace('"', '\\"') + '"'


def _gltf_external(src: Path) -> list[str]:
    if src.suffix.lower() != ".gltf":
        return []
    import json
    from urllib.parse import unquote
    doc = json.loads(src.read_text())
    return [unquote(b["uri"]) for b in doc.get("buffers", []) if "uri" in b and not b["uri"].startswith("data:")]


def _gltf_joints(found, m, J, P, up, forward) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Heads from the mapped bones' bind positions; tails from the next joint of the chain,
    the children of hands and feet, or the mesh (head: its top)."""
    heads = {j: J[b] for j, b in found.items()}
    present = set(found)
    kids = {i: [k for k in range(len(J)) if m.joint_parents[k] == i] for i in range(len(J))}
    height = float(np.ptp(P @ up))
    tails = {}
    chain_child = {}
    for j in present:
        p = _rig_parent(j, present)
        if p is not None and not (p == "chest" and j.startswith(("clavicle", "upperarm"))) \
                and not (p == "hips" and j.startswith("upperleg")):
            chain_child[p] = j
    for j in present:
        if j in chain_child:
            tails[j] = heads[chain_child[j]]
        elif j == "head":
            top = float((P @ up).max())
            tails[j] = heads[j] + (top - heads[j] @ up) * up
        elif j.startswith(("hand", "foot")):
            b = found[j]
            ch = [k for k in kids[b] if np.linalg.norm(J[k] - J[b]) > 0.01 * height]
            if ch:
                tails[j] = J[ch].mean(0)
            elif j.startswith("foot"):
                tails[j] = heads[j] + 0.12 * height * forward - (heads[j] @ up - (P @ up).min()) * 0.7 * up
            else:
                parent = heads[_rig_parent(j, present)]
                tails[j] = heads[j] + (heads[j] - parent) / 3.0
        else:
            tails[j] = heads[j] + 0.05 * height * up
    for j in present:        # no bone shorter than 1 mm (the rig loader refuses those)
        if np.linalg.norm(tails[j] - heads[j]) < 2e-3:
            tails[j] = heads[j] + 0.02 * height * up
    return {j: (heads[j], tails[j]) for j in RIG_JOINTS if j in present}


# ----------------------------------------------------------------------------------- bare mesh

def _import_bare(src: Path, out: Path, name: str, units: str | None, up, forward) -> ImportResult:
    from nodes.skin.rig_weights import load_mesh
    if src.suffix.lower() in (".glb", ".gltf"):
        from .gltf import load_skinned
        mm = load_skinned(src)
        V, F = mm.vertices, mm.faces
        mesh_name = "mesh.obj"
        _write_obj(out / mesh_name, V, F, [f"{src.name}: skinned meshes in the bind pose"])
    else:
        V, F = load_mesh(src)
        mesh_name = src.name
        if src.resolve() != (out / src.name).resolve():
            shutil.copyfile(src, out / src.name)
    up = np.array([0.0, 1.0, 0.0]) if up is None else up
    height = float(np.ptp(V @ up))
    u = _guess_units(height, src, units, allow_any=True)
    fwd = forward if forward is not None else detect_forward(V, up, F=F, name=str(src))
    joints = embed_skeleton(V, F, up, fwd, name=str(src))
    licences = _copy_licences(src, out)
    rig_file = _write_rig(out, name,
                          [f"{src.name}: skeleton embedded by `depthpuppet rig import` (no skeleton in the file);",
                           f"mesh and joints in {u} (units), bone-heat weights. Licence: {', '.join(licences) or 'see the source'}."],
                          joints, [f"mesh: {mesh_name}"], up, fwd, units=u)
    return ImportResult(rig_file, src, "embedded", units=u, up=str(_axis_name(up)), forward=str(_axis_name(fwd)),
                        height_m=height * _unit_scale(u),
                        notes=[] if u in UNITS else [f"no length unit makes it 1-2.6 m tall: units {u} (1.75 m) assumed"])


def _unit_scale(u: str) -> float:
    return UNITS[u] if u in UNITS else float(u)

"""MakeHuman skeletons (``.mhskel``) and their coarsening to the bones a 15-joint sensor drives.

A ``.mhskel`` file (MakeHuman 1.x, JSON) lists bones with a parent and the names of a head and a
tail *joint*; each joint is a list of vertex indices of the base mesh ``base.obj`` whose mean is
the joint's position (MakeHuman's ``skeleton.py`` does the same). The default skeleton has 163
bones (fingers, face, toes …) — far more than 15 sensor joints can drive. :func:`coarsen` keeps a
few *anchor* bones and maps every other bone to its nearest anchored ancestor, so it follows its
parent; the same mapping sums the artist's per-bone weights onto the coarse bones.

Run ``python -m nodes.rig.mhskel ../shared/data/meshes/makehuman rigs/makehuman`` to rebuild the
shipped MakeHuman rig (``rig.yaml``, the body mesh ``body.obj``, the artist weights).
"""

from __future__ import annotations

import argparse
import json
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from nodes.errors import UserError


@dataclass(frozen=True)
class MhSkeleton:
    names: tuple[str, ...]
    parents: np.ndarray     # (B,) int, -1 for the root; parents precede children
    heads: np.ndarray       # (B, 3) mesh units
    tails: np.ndarray       # (B, 3)

    def index(self, name: str) -> int:
        return self.names.index(name)


def read_obj(path: str | Path) -> tuple[np.ndarray, dict[str, list[list[int]]]]:
    """All vertices (V, 3) of an OBJ file and its faces per group (0-based vertex indices)."""
    path = Path(path)
    verts: list[list[float]] = []
    groups: dict[str, list[list[int]]] = {}
    current = groups.setdefault("default", [])
    try:
        with path.open() as fh:
            for line in fh:
                if line.startswith("v "):
                    verts.append([float(x) for x in line.split()[1:4]])
                elif line.startswith("g ") or line.startswith("o "):
                    current = groups.setdefault(line.split(maxsplit=1)[1].strip(), [])
                elif line.startswith("f "):
                    current.append([int(t.split("/")[0]) - 1 for t in line.split()[1:]])
    except (OSError, ValueError) as exc:
        raise UserError(f"{path}: cannot read OBJ mesh ({exc})") from None
    return np.array(verts, dtype=np.float64), {g: f for g, f in groups.items() if f}


def load_mhskel(path: str | Path, vertices: np.ndarray) -> MhSkeleton:
    """Bones of a ``.mhskel`` file, joint positions from the base mesh ``vertices``."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
        bones, joints = doc["bones"], doc["joints"]
    except (OSError, ValueError, KeyError) as exc:
        raise UserError(f"{path}: expected a MakeHuman .mhskel JSON file with 'bones' and 'joints' ({exc})") from None
    pos = {}
    for jn, idx in joints.items():
        idx = np.asarray(idx, dtype=np.int64)
        if idx.size == 0 or idx.max() >= len(vertices):
            raise UserError(f"{path}: field 'joints.{jn}': expected vertex indices below {len(vertices)}")
        pos[jn] = vertices[idx].mean(axis=0)
    order: list[str] = []
    placed: set[str] = set()
    pending = list(bones)
    while pending:
        progress = False
        for b in list(pending):
            p = bones[b].get("parent")
            if p is None or p in placed:
                order.append(b)
                placed.add(b)
                pending.remove(b)
                progress = True
        if not progress:
            raise UserError(f"{path}: field 'bones': unknown parent or cycle among {sorted(pending)[:5]}")
    names = tuple(order)
    parents = np.array([-1 if bones[b].get("parent") is None else names.index(bones[b]["parent"])
                        for b in names], dtype=np.int64)
    heads = np.array([pos[bones[b]["head"]] for b in names])
    tails = np.array([pos[bones[b]["tail"]] for b in names])
    return MhSkeleton(names, parents, heads, tails)


def coarsen(skel: MhSkeleton, anchors: dict[str, str]) -> tuple[list[str], list[str | None], dict[str, list[str]]]:
    """Coarse joints from anchor bones (coarse name -> anchor bone name).

    Returns the coarse names (parents first), each one's coarse parent, and for each coarse joint
    the source bones that follow it (every bone goes to its nearest anchored ancestor-or-self).
    """
    anchor_of = {bone: coarse for coarse, bone in anchors.items()}
    missing = [b for b in anchors.values() if b not in skel.names]
    if missing:
        raise UserError(f"mhskel: anchor bones not in the skeleton: {missing}")

    def owner(i: int) -> str | None:
        while i >= 0:
            if skel.names[i] in anchor_of:
                return anchor_of[skel.names[i]]
            i = int(skel.parents[i])
        return None

    members: dict[str, list[str]] = {c: [] for c in anchors}
    for i, b in enumerate(skel.names):
        o = owner(i)
        if o is None:
            raise UserError(f"mhskel: bone {b!r} has no anchored ancestor (anchor the root)")
        members[o].append(b)
    parent = {c: owner(int(skel.parents[skel.index(anchors[c])])) for c in anchors}
    order = list(anchors)                 # keep the caller's order when it lists parents first
    if any(parent[c] is not None and order.index(parent[c]) > k for k, c in enumerate(order)):
        order = sorted(anchors, key=lambda c: skel.index(anchors[c]))
    return order, [parent[c] for c in order], members


# The shipped coarse MakeHuman rig: coarse joint -> (anchor bone, bone whose tail ends it).
MAKEHUMAN_COARSE: dict[str, tuple[str, str]] = {
    "hips": ("root", "spine05"),
    "spine": ("spine04", "spine03"),
    "chest": ("spine02", "spine01"),
    "neck": ("neck01", "neck03"),
    "head": ("head", "head"),
}
for _s in ("L", "R"):
    MAKEHUMAN_COARSE.update({
        f"clavicle.{_s}": (f"clavicle.{_s}", f"shoulder01.{_s}"),
        f"upperarm.{_s}": (f"upperarm01.{_s}", f"upperarm02.{_s}"),
        f"lowerarm.{_s}": (f"lowerarm01.{_s}", f"lowerarm02.{_s}"),
        f"hand.{_s}": (f"wrist.{_s}", f"metacarpal2.{_s}"),
        f"upperleg.{_s}": (f"upperleg01.{_s}", f"upperleg02.{_s}"),
        f"lowerleg.{_s}": (f"lowerleg01.{_s}", f"lowerleg02.{_s}"),
        f"foot.{_s}": (f"foot.{_s}", f"foot.{_s}"),
    })

NITE_DRIVE = {
    "hips": ["R_HIP", "L_HIP"], "spine": ["PELVIS", "TORSO"], "chest": ["TORSO", "NECK"],
    "neck": ["NECK", "HEAD"],
    "clavicle.L": ["NECK", "L_SHOULDER"], "upperarm.L": ["L_SHOULDER", "L_ELBOW"],
    "lowerarm.L": ["L_ELBOW", "L_HAND"],
    "clavicle.R": ["NECK", "R_SHOULDER"], "upperarm.R": ["R_SHOULDER", "R_ELBOW"],
    "lowerarm.R": ["R_ELBOW", "R_HAND"],
    "upperleg.L": ["L_HIP", "L_KNEE"], "lowerleg.L": ["L_KNEE", "L_FOOT"],
    "upperleg.R": ["R_HIP", "R_KNEE"], "lowerleg.R": ["R_KNEE", "R_FOOT"],
}


def _fmt(v) -> str:
    return "[" + ", ".join(f"{x:.5f}" for x in v) + "]"


def write_rig_yaml(path: Path, *, name: str, header: list[str], joints, drive, landmarks,
                   extra: list[str] | None = None, up: str = "+y", forward: str = "+z", units: str = "m") -> None:
    """Write a rig file in the documented layout (one joint per line, readable diffs)."""
    lines = [f"# {h}" for h in header]
    lines += [f"name: {name}", f"units: {units}", f"up: {up}", f"forward: {forward}"]
    lines += extra or []
    lines.append("joints:")
    for jn, parent, head, tail in joints:
        p = "null" if parent is None else parent
        lines.append(f"  - {{name: {jn}, parent: {p}, head: {_fmt(head)}, tail: {_fmt(tail)}}}")
    lines.append("sensor: nite15")
    lines.append("drive:            # rig joint: [from, to] sensor joints whose direction the bone follows")
    for jn, bone in drive.items():
        lines.append(f"  {jn}: [{bone[0]}, {bone[1]}]")
    lines.append("landmarks:        # sensor joint: rig joint (its head), or {joint, at: fraction} / {joint, position}")
    for pt, spec in landmarks.items():
        if isinstance(spec, str):
            lines.append(f"  {pt}: {spec}")
        elif "position" in spec:
            lines.append(f"  {pt}: {{joint: {spec['joint']}, position: {_fmt(spec['position'])}}}")
        else:
            lines.append(f"  {pt}: {{joint: {spec['joint']}, at: {spec['at']}}}")
    path.write_text("\n".join(lines) + "\n")


def build_makehuman_rig(src: Path, out: Path, name: str = "makehuman") -> Path:
    """Write ``out/rig.yaml``, ``out/body.obj`` (body group, metres, triangles) and copy the
    artist weights and licence from the MakeHuman folder ``src``."""
    src, out = Path(src), Path(out)
    out.mkdir(parents=True, exist_ok=True)
    verts, groups = read_obj(src / "base.obj")
    faces = np.array(groups["body"], dtype=np.int64)
    used = np.unique(faces)
    # The body group uses vertices 0..13379 in order, so indices match the artist weights file.
    if not (used == np.arange(len(used))).all():
        raise UserError(f"{src / 'base.obj'}: group 'body': expected vertices 0..N-1")
    tris = np.concatenate([faces[:, [0, 1, 2]], faces[:, [0, 2, 3]]]) if faces.shape[1] == 4 else faces
    scale = 0.1                                   # MakeHuman decimetres -> metres
    body = verts[: len(used)] * scale
    with (out / "body.obj").open("w") as fh:
        fh.write("# MakeHuman 1.x base mesh, group 'body' only, metres, triangulated (CC0)\n")
        fh.write("".join(f"v {x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in body))
        fh.write("".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in tris))
    shutil.copyfile(src / "default_weights.mhw", out / "default_weights.mhw")
    shutil.copyfile(src / "LICENSE.ASSETS.md", out / "LICENSE.md")

    skel = load_mhskel(src / "default.mhskel", verts)
    anchors = {c: a for c, (a, _) in MAKEHUMAN_COARSE.items()}
    order, parents, members = coarsen(skel, anchors)
    heads = {c: skel.heads[skel.index(MAKEHUMAN_COARSE[c][0])] * scale for c in order}
    tails = {c: skel.tails[skel.index(MAKEHUMAN_COARSE[c][1])] * scale for c in order}
    hip_l, hip_r = heads["upperleg.L"], heads["upperleg.R"]
    heads["hips"] = 0.5 * (hip_l + hip_r)        # pivot the pelvis at the hip centre
    for s in ("L", "R"):                          # the hand bone ends at the middle knuckle
        tails[f"hand.{s}"] = skel.heads[skel.index(f"finger3-1.{s}")] * scale
        toes = [skel.heads[skel.index(f"toe{k}-1.{s}")] for k in range(1, 6)]
        tails[f"foot.{s}"] = np.mean(toes, axis=0) * scale
    shoulder_mid = 0.5 * (heads["upperarm.L"] + heads["upperarm.R"])
    landmarks: dict = {
        "HEAD": {"joint": "head", "at": 0.5},
        # NiTE's NECK sits on the shoulder line: a point of the chest at the shoulders' height.
        "NECK": {"joint": "chest", "position": [0.0, shoulder_mid[1], shoulder_mid[2]]},
        "TORSO": "chest",
    }
    for s in ("L", "R"):
        landmarks.update({f"{s}_SHOULDER": f"upperarm.{s}", f"{s}_ELBOW": f"lowerarm.{s}",
                          f"{s}_HAND": f"hand.{s}", f"{s}_HIP": f"upperleg.{s}",
                          f"{s}_KNEE": f"lowerleg.{s}", f"{s}_FOOT": f"foot.{s}"})
    extra = ["mesh: body.obj", "artist_weights: {file: default_weights.mhw, format: mhw}",
             "artist_bones:     # rig joint: MakeHuman bones whose artist weights it takes (they follow it)"]
    extra += [f"  {c}: [{', '.join(members[c])}]" for c in order]
    write_rig_yaml(out / "rig.yaml", name=name,
                   header=["MakeHuman 1.x default body and skeleton (CC0), coarsened from 163 bones to the",
                           "19 a 15-joint sensor drives. Generated by: python -m nodes.rig.mhskel "
                           "../shared/data/meshes/makehuman rigs/makehuman"],
                   joints=[(c, p, heads[c], tails[c]) for c, p in zip(order, parents)],
                   drive=NITE_DRIVE, landmarks=landmarks, extra=extra)
    return out / "rig.yaml"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="Build the coarse MakeHuman rig from MakeHuman's files.")
    ap.add_argument("src", type=Path, help="folder with base.obj, default.mhskel, default_weights.mhw")
    ap.add_argument("out", type=Path, help="output rig folder, e.g. rigs/makehuman")
    args = ap.parse_args(argv)
    print(build_makehuman_rig(args.src, args.out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

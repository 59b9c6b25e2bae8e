"""``depthpuppet rig``: import a character, build its bone weights, check what was mapped.

    depthpuppet rig import CHARACTER.glb|.gltf|.obj -o rigs/NAME [--units cm] [--up +z] [--bone hips=Pelvis]
    depthpuppet rig build RIG.yaml [-o WEIGHTS.npz] [--weights heat|artist] [--force]
    depthpuppet rig check RIG.yaml [--png rest.png]
"""

from __future__ import annotations

import argparse
import shutil
import time
from pathlib import Path

from nodes.errors import UserError

STAGES = ("mesh", "distances", "visibility", "factorise", "solve", "normalise", "cache")


def register(subparsers: argparse._SubParsersAction) -> None:
    rig = subparsers.add_parser("rig", help="character rigs: import, bone weights, check")
    verbs = rig.add_subparsers(dest="rig_cmd", required=True, metavar="{import,build,check}")

    imp = verbs.add_parser(
        "import", help="make a rig folder from a character file (glTF/GLB with a skin, or a bare mesh)",
        description="Import a rigged glTF/GLB (every skinned mesh, bones mapped to the 19-joint humanoid, "
                    "its weights kept as artist weights) or a bare mesh (skeleton embedded), write "
                    "OUT/rig.yaml and build the bone weights, so the demo can use it at once.")
    imp.add_argument("character", help="a .glb, .gltf or .obj/.ply/.stl/.off file")
    imp.add_argument("-o", "--output", required=True, help="rig folder to write, e.g. rigs/mychar")
    imp.add_argument("--name", help="rig name (default: the folder's name)")
    imp.add_argument("--units", choices=("m", "dm", "cm", "mm"), help="the file's length unit (default: detected)")
    imp.add_argument("--up", help="the file's up axis, e.g. +y (default: +y)")
    imp.add_argument("--forward", help="the way the character faces, e.g. +z (default: from its feet)")
    imp.add_argument("--bone", action="append", default=[], metavar="JOINT=BONE",
                     help="map a rig joint (hips, chest, upperarm.L, …) to a source bone by name")
    imp.add_argument("--embed", action="store_true", help="ignore the file's skeleton: embed one")
    imp.add_argument("--no-build", action="store_true", help="do not compute the weights now")
    imp.set_defaults(func=_cmd_import)

    build = verbs.add_parser(
        "build", help="compute a rig's bone weights (heat equilibrium or artist) into its cache",
        description="Compute the bone weights of RIG.yaml's mesh and cache them next to the rig "
                    "(weights.<method>.npz), so that the skin node starts instantly. A current "
                    "cache is reused unless --force.")
    build.add_argument("rig", help="rig file, e.g. rigs/makehuman/rig.yaml")
    build.add_argument("-o", "--output", help="also write the weights to this .npz")
    build.add_argument("--weights", choices=("heat", "artist"), default="heat",
                       help="heat: Baran & Popović bone heat (default); artist: the rig's artist weights")
    build.add_argument("--force", action="store_true", help="recompute even if the cache is current")
    build.add_argument("--no-progress", action="store_true", help="no progress bar")
    build.set_defaults(func=_cmd_build)

    check = verbs.add_parser("check", help="print a rig's joints and bone map; draw its rest pose by dominant bone")
    check.add_argument("rig", help="rig file")
    check.add_argument("--weights", choices=("heat", "artist"), default="heat")
    check.add_argument("--png", help="picture to write (default: RIG_DIR/check.<weights>.png)")
    check.set_defaults(func=_cmd_check)


def _cmd_import(args) -> int:
    from nodes.rig.importer import import_character
    bones = {}
    for item in args.bone:
        j, sep, b = item.partition("=")
        if not sep or not j or not b:
            raise UserError(f"--bone '{item}': expected JOINT=BONE, e.g. hips=mixamorig:Hips")
        bones[j] = b
    t0 = time.perf_counter()
    r = import_character(args.character, args.output, name=args.name, units=args.units, up=args.up,
                         forward=args.forward, bones=bones, embed=args.embed, build=not args.no_build)
    print(f"{r.rig_file}: {r.kind} import of {r.source.name} in {time.perf_counter() - t0:.2f} s "
          f"(units {r.units}, up {r.up}, forward {r.forward}"
          + (f", {r.height_m:.2f} m tall" if r.height_m else "") + ")")
    if r.mapping:
        print("  mapped: " + ", ".join(f"{j} <- {b}" for j, b in r.mapping.items()))
        n = sum(len(v) for v in r.followers.values()) - len(r.mapping) - len(r.unmapped)
        print(f"  {n} more bones follow their nearest mapped ancestor; "
              + (f"{len(r.unmapped)} with none go to the hips: {', '.join(r.unmapped)}" if r.unmapped else "none unmapped"))
    for note in r.notes:
        print(f"  note: {note}")
    return 0


def _cmd_build(args) -> int:
    from tqdm import tqdm

    from nodes.paths import resolve
    from nodes.rig import load_rig
    from nodes.skin.rig_weights import rig_weights

    rig = load_rig(resolve(args.rig, "rig file"))
    t0 = time.perf_counter()
    with tqdm(total=len(STAGES), desc=f"rig build {rig.name}", unit="step", leave=False,
              disable=args.no_progress, bar_format="{desc}: {n_fmt}/{total_fmt} {postfix} [{elapsed}]") as bar:
        def step(stage: str) -> None:
            bar.set_postfix_str(stage)
            bar.update(1)

        step("mesh")
        result = rig_weights(rig, args.weights, force=args.force, progress=step)
        bar.update(bar.total - bar.n)
    elapsed = time.perf_counter() - t0
    source = "cached" if result.from_cache else "computed"
    print(f"{rig.name}: {len(result.vertices)} vertices, {rig.n_joints} joints, {args.weights} weights "
          f"{source} in {elapsed:.2f} s -> {result.cache or '(not cached)'}")
    if args.output:
        if result.cache is None:
            raise UserError(f"{args.output}: nothing to copy (the cache could not be written)")
        out = Path(args.output)
        out.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(result.cache, out)
        print(f"wrote {out}")
    return 0


def _cmd_check(args) -> int:
    import numpy as np

    from nodes.paths import resolve
    from nodes.rig import load_rig
    from nodes.rig.picture import dominant_bone_picture
    from nodes.skin.rig_weights import rig_weights

    rig = load_rig(resolve(args.rig, "rig file"))
    print(f"{rig.name}: {rig.n_joints} joints, up {rig.up.tolist()}, forward {rig.forward.tolist()}, mesh {rig.mesh_path}")
    for j, n in enumerate(rig.joint_names):
        p = rig.parents[j]
        src = rig.artist_bones.get(n, ())
        drive = rig.drive.get(n)
        print(f"  {n:<12} parent {rig.joint_names[p] if p >= 0 else '-':<12} head {np.round(rig.rest_positions[j], 3).tolist()}"
              + (f"  drive {drive[0]}->{drive[1]}" if drive else "")
              + (f"  <- {len(src)} bones: {', '.join(src[:4])}{' …' if len(src) > 4 else ''}" if src else ""))
    sw = rig_weights(rig, args.weights)
    dom = sw.indices[:, 0]
    counts = np.bincount(dom, minlength=rig.n_joints)
    print("  vertices by dominant bone: " + ", ".join(f"{rig.joint_names[j]} {c}" for j, c in enumerate(counts) if c))
    png = Path(args.png) if args.png else Path(rig.path).parent / f"check.{args.weights}.png"
    dominant_bone_picture(png, sw.vertices, sw.faces, dom, rig.up, rig.forward, rig.rest_positions, rig.rest_tails)
    print(f"wrote {png}")
    return 0

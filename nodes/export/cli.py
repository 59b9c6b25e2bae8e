"""``depthpuppet export TAKE.mcap --bvh OUT.bvh --gltf OUT.glb [--rig RIG]`` — a take to files an
animator imports (wired into ``nodes/cli.py`` by ``register``).

A bag with ``/pose`` is exported as recorded. A bag with only ``/skeleton`` first goes through the
graph's chain (clean → retarget → filter) with the settings of the nodes in a launch file
(``--settings``, default ``launch/demo.yaml``), validated by the nodes' own parameter
declarations; ``--set clean.lag=2 --set retarget.method=paper`` overrides one of them.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from nodes.errors import UserError

STAGES = ("clean", "retarget", "filter")


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "export", help="export a take (bag) as BVH and/or an animated glTF character (GLB)",
        description="Export a take (bag) as BVH and/or an animated, skinned glTF character. A bag with "
                    "/pose is exported as recorded; a bag with only /skeleton first goes through the graph's "
                    "clean -> retarget -> filter chain with the settings of the nodes in --settings.")
    p.add_argument("bag", help="take: a bag with /pose, or with /skeleton (run through the graph's chain)")
    p.add_argument("--bvh", metavar="OUT.bvh", help="write the skeleton's motion as BVH")
    p.add_argument("--gltf", "--glb", dest="gltf", metavar="OUT.glb",
                   help="write the character (mesh, skin, skeleton, animation) as binary glTF (.gltf: JSON)")
    p.add_argument("--rig", help="character rig (default: the settings' retarget rig, or rigs/<bag's rig>/rig.yaml)")
    p.add_argument("--weights", choices=("heat", "artist"), default="heat", help="GLB skin weights")
    p.add_argument("--units", choices=("m", "cm"), default="m", help="BVH length unit (default m)")
    p.add_argument("--from", dest="source", choices=("auto", "pose", "skeleton"), default="auto",
                   help="auto: the bag's /pose if it has one, else /skeleton through the chain; skeleton: "
                        "re-run the chain even when /pose was recorded")
    p.add_argument("--settings", default="launch/demo.yaml",
                   help="launch file whose clean/retarget/filter nodes give the /skeleton chain's settings")
    p.add_argument("--set", action="append", default=[], metavar="STAGE.KEY=VALUE", dest="overrides",
                   help=f"override a chain setting; STAGE is one of {', '.join(STAGES)}")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=_export)


def chain_settings(settings: str, overrides: list[str]) -> tuple[dict, str]:
    """Validated parameters of the clean, retarget and filter stages of a launch file, plus the
    retarget's rig path. Parameter meanings, defaults and checks are the nodes' own."""
    from nodes.filter.node import FilterNode
    from nodes.paths import resolve
    from nodes.retarget.node import RetargetNode
    from nodes.runtime.launch import load_launch
    from nodes.runtime.params import parse_assignments, validate
    from nodes.runtime.registry import node_types

    path = resolve(settings, "launch file")
    desc = load_launch(path)
    found: dict[str, tuple[dict, str]] = {}
    targets = node_types()      # type name -> "module:Class"; nothing else is imported
    for spec in desc.nodes:
        target = targets.get(spec.node_type, spec.node_type)
        if target == f"{FilterNode.__module__}:{FilterNode.__name__}":
            stage = "clean" if spec.params.get("input", "skeleton") == "skeleton" else "filter"
        elif target == f"{RetargetNode.__module__}:{RetargetNode.__name__}":
            stage = "retarget"
        else:
            continue
        found.setdefault(stage, (dict(spec.params), spec.where or str(path)))
    declared = {"clean": FilterNode.parameters, "filter": FilterNode.parameters, "retarget": RetargetNode.parameters}
    by_stage: dict[str, list[str]] = {s: [] for s in STAGES}
    for item in overrides:
        stage, dot, rest = item.partition(".")
        if not dot or stage not in STAGES:
            raise UserError(f"--set '{item}': expected STAGE.KEY=VALUE with STAGE one of {', '.join(STAGES)}")
        by_stage[stage].append(rest)
    out = {}
    for stage in STAGES:
        if stage not in found:
            if stage == "filter":   # a /pose filter after retarget is optional (the shipped graphs have none)
                if by_stage[stage]:
                    raise UserError(f"--set filter.…: {path} has no /pose filter node (input: pose)")
                out[stage] = None
                continue
            raise UserError(f"{path}: expected a {'retarget' if stage == 'retarget' else 'filter'} node "
                            f"for the '{stage}' stage"
                            + (" (input: skeleton)" if stage == "clean" else ""))
        params, where = found[stage]
        params.update(parse_assignments(declared[stage], by_stage[stage], f"--set {stage}"))
        out[stage] = validate(declared[stage], params, f"{where}: node for '{stage}'")
    if out["clean"].input != "skeleton" or (out["filter"] is not None and out["filter"].input != "pose"):
        raise UserError("--set: the clean stage filters skeletons and the filter stage poses (leave 'input' alone)")
    if any(out[s] is not None and out[s].lag >= out[s].window for s in ("clean", "filter")):
        raise UserError("--set: parameter 'lag': expected < window")
    return out, out["retarget"].rig


def _bag_rig_name(bag: Path) -> str | None:
    """The rig named by the bag's first /pose (or /rig), if any."""
    from nodes.bag.bagfile import BagReader
    for bm in BagReader(bag).messages(["/pose", "/rig"]):
        m = bm.decode()
        return m.rig if bm.type_name == "Pose" else getattr(m, "name", None)
    return None


def _choose_rig(args, bag: Path, default_rig: str):
    from nodes.paths import REPO_ROOT, resolve
    from nodes.rig import load_rig
    if args.rig:
        return load_rig(resolve(args.rig, "rig file"))
    rig = load_rig(resolve(default_rig, "rig file"))
    name = _bag_rig_name(bag)
    if name and name != rig.name:
        candidate = REPO_ROOT / "rigs" / name / "rig.yaml"
        if candidate.is_file():
            other = load_rig(candidate)
            if other.name == name:
                return other
    return rig


def _export(args) -> int:
    from tqdm import tqdm

    from nodes.paths import resolve

    from .take import read_take
    from .take_writer import TakeWriter, check_writable

    if not args.bvh and not args.gltf:
        raise UserError("export: give --bvh OUT.bvh and/or --gltf OUT.glb")
    for path, what in ((args.bvh, "BVH output"), (args.gltf, "glTF output")):
        if path:
            check_writable(path, what)
    bag = resolve(args.bag, "bag")
    stages, default_rig = chain_settings(args.settings, args.overrides)
    rig = _choose_rig(args, bag, default_rig)
    quiet = args.no_progress
    bars: dict[str, tqdm] = {}
    titles = {"read": (f"reading {bag.name}", "msg"), "chain": ("clean → retarget → filter", "frame")}

    def progress(stage: str, done: int, total: int | None) -> None:
        if stage not in bars:
            for b in bars.values():
                b.close()
            desc, unit = titles[stage]
            bars[stage] = tqdm(desc=desc, unit=unit, total=total, disable=quiet or None, leave=False,
                               file=sys.stderr)
        bars[stage].update(done - bars[stage].n)

    try:
        take = read_take(bag, rig, clean=stages["clean"], retarget=stages["retarget"], filter=stages["filter"],
                         source=args.source, progress=progress)
    finally:
        for b in bars.values():
            b.close()
    writer = TakeWriter(rig, bvh=args.bvh, gltf=args.gltf, units=args.units, weights=args.weights,
                        period=take.frame_time)
    try:
        for t in tqdm(range(take.n_frames), desc="writing", unit="frame", disable=quiet or None, leave=False,
                      file=sys.stderr):
            writer.add(take.stamps[t], take.rotations[t], take.root_translations[t])
    finally:
        writer.close()
    via = "" if take.source == "/pose" else " (/skeleton through clean → retarget → filter)"
    print(f"{writer.summary()}; rig {rig.name}, from {take.source}{via} of {bag}"
          + (f"; {take.skipped} frame(s) with a non-increasing stamp left out" if take.skipped else ""))
    return 0

"""``depthpuppet rig build RIG.yaml [-o WEIGHTS.npz]``: compute (or refresh) a rig's bone weights."""

from __future__ import annotations

import argparse
import shutil
import time
from pathlib import Path

from tqdm import tqdm

from nodes.errors import UserError

STAGES = ("mesh", "distances", "visibility", "factorise", "solve", "normalise", "cache")


def register(subparsers: argparse._SubParsersAction) -> None:
    rig = subparsers.add_parser("rig", help="character rigs: bone weights")
    verbs = rig.add_subparsers(dest="rig_cmd", required=True, metavar="{build}")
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


def _cmd_build(args) -> int:
    from nodes.rig import load_rig
    from nodes.paths import resolve

    from .rig_weights import rig_weights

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

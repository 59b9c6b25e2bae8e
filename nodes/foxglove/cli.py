"""``depthpuppet bag export --foxglove IN.mcap -o OUT.mcap`` (added to ``bag`` by ``register_bag``)."""

from __future__ import annotations

import argparse


def register_bag(sub: argparse._SubParsersAction) -> None:
    e = sub.add_parser("export", help="convert a bag for another tool (--foxglove: Foxglove's schemas)",
                       description="Convert a depthpuppet bag into an MCAP file that Foxglove (or Lichtblick) "
                                   "shows with its stock panels: skeleton, rig and character in 3D (SceneUpdate), "
                                   "joint frames (FrameTransforms), depth (RawImage), diagnostics (JSON).")
    e.add_argument("bag", help="depthpuppet bag (MCAP) to read")
    e.add_argument("--foxglove", action="store_true", required=True, help="write Foxglove schemas (the one format)")
    e.add_argument("-o", "--output", required=True, help="MCAP file to write")
    e.add_argument("-f", "--force", action="store_true", help="overwrite OUTPUT if it exists")
    e.add_argument("--skeletons", nargs="+", default=["/skeleton", "/skeleton/filtered"], metavar="TOPIC",
                   help="Skeleton topics to draw (default /skeleton /skeleton/filtered)")
    e.add_argument("--compression", choices=("zstd", "lz4", "none"), default="zstd")
    e.add_argument("--allow-truncated", action="store_true", help="export a damaged bag up to the damage")
    e.add_argument("--no-progress", action="store_true")
    e.set_defaults(func=_export)


def _export(args) -> int:
    from nodes.bag.info import bag_info
    from pathlib import Path

    from nodes.foxglove.export import check_paths, export_foxglove
    from nodes.paths import resolve
    bag = resolve(args.bag, "bag")
    check_paths(bag, Path(args.output), overwrite=args.force, allow_truncated=args.allow_truncated)
    total = bag_info(bag, allow_truncated=args.allow_truncated).count
    bar = None
    if not args.no_progress:
        from tqdm import tqdm
        bar = tqdm(total=total, unit="msg", desc="export", leave=False, disable=None)  # none off a terminal
    try:
        summary = export_foxglove(bag, args.output, overwrite=args.force, skeleton_topics=args.skeletons,
                                  allow_truncated=args.allow_truncated, compression=args.compression,
                                  progress=(lambda n: bar.update(1)) if bar else None)
    finally:
        if bar is not None:
            bar.close()
    written = ", ".join(f"{t} {n}" for t, n in sorted(summary["written"].items()))
    print(f"{args.output}: {sum(summary['written'].values())} Foxglove messages from {summary['read']} "
          f"({written})" + "".join(f"; {t}: {n} dropped" for t, n in sorted(summary["dropped"].items())))
    return 0

"""``depthpuppet bag record | play | info | import`` (wired into ``nodes/cli.py`` by ``register``)."""

from __future__ import annotations

import argparse
import importlib
import json


BAG_VERB_MODULES = ("nodes.depth_sim.cli", "nodes.foxglove.cli")


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("bag", help="record, play, inspect and import bags (MCAP files)")
    sub = p.add_subparsers(dest="bag_cmd", required=True, metavar="record|play|info|import|…")

    r = sub.add_parser("record", help="record topics of the running graph to an MCAP bag")
    r.add_argument("topics", nargs="*", metavar="TOPIC", help="topics to record")
    r.add_argument("-a", "--all", action="store_true", help="record every topic")
    r.add_argument("-o", "--output", default="", help="bag file (default take-DATE-TIME.mcap)")
    r.add_argument("-x", "--exclude", action="append", default=[], metavar="TOPIC", help="with -a: skip TOPIC")
    r.add_argument("--compression", choices=("none", "zstd", "lz4"), default="none")
    r.add_argument("--chunk-size", type=int, default=256 * 1024, help="bytes (default 256 KiB)")
    r.add_argument("--chunk-seconds", type=float, default=1.0, help="close a chunk at least this often")
    r.add_argument("--queue", type=int, default=1000, help="receive queue per subscription (messages)")
    r.add_argument("--name", default="record", help="node name")
    r.set_defaults(func=_record)

    pl = sub.add_parser("play", help="play a bag into the graph (same topics, recorded timing)")
    pl.add_argument("bag")
    pl.add_argument("-r", "--rate", type=float, default=1.0, help="speed factor")
    pl.add_argument("-l", "--loop", action="store_true")
    pl.add_argument("-s", "--start", type=float, default=0.0, help="skip the first S seconds")
    pl.add_argument("--topics", nargs="+", default=[], metavar="TOPIC", help="only these topics")
    pl.add_argument("--fast", action="store_true", help="as fast as the graph consumes, without loss")
    pl.add_argument("--pace-on", default="", metavar="TOPIC", help="fast mode: topic acknowledging frames")
    pl.add_argument("--window", type=int, default=16, help="fast mode with --pace-on: frames in flight")
    pl.add_argument("--wait-for", nargs="+", default=[], metavar="TOPIC",
                    help="wait for subscribers on these topics before playing")
    pl.add_argument("--wait-timeout", type=float, default=10.0)
    pl.add_argument("--restamp", action="store_true", help="shift stamps so playback starts now")
    pl.add_argument("--no-progress", action="store_true")
    pl.add_argument("--allow-truncated", action="store_true", help="play a damaged bag up to the damage")
    pl.add_argument("--name", default="replay", help="node name")
    pl.set_defaults(func=_play)

    i = sub.add_parser("info", help="topics, types, counts, duration, rates, gaps, closed or not")
    i.add_argument("bag")
    i.add_argument("--json", action="store_true", help="machine-readable output")
    i.add_argument("--allow-truncated", action="store_true", help="report a damaged bag up to the damage")
    i.set_defaults(func=_info)

    im = sub.add_parser("import", help="convert a dataset file to a bag of canonical /skeleton messages")
    im.add_argument("format", choices=("cad60", "utkinect", "msr3d", "bvh"))
    im.add_argument("input")
    im.add_argument("-o", "--output", required=True)
    im.add_argument("--start", type=float, default=None,
                    help="stamp of the first frame (s since the epoch; default: the time of the import, so "
                         "latencies shown on playback are ages, not 56 years)")
    im.add_argument("--mirror", action="store_true", help="cad60: negate x and swap L/R (other OpenNI convention)")
    im.add_argument("--hand", choices=("hand", "wrist"), default="hand", help="utkinect/msr3d: source of NiTE HAND")
    im.add_argument("--foot", choices=("ankle", "foot"), default="ankle", help="utkinect/msr3d: source of NiTE FOOT")
    im.add_argument("--rate-hz", type=float, default=30.0, help="bvh: output rate (downsampled)")
    im.add_argument("--seed", type=int, default=0, help="bvh: sensor-model seed")
    im.add_argument("--wrong-frame-rate", type=float, default=0.02, help="bvh: fraction of wrong frames")
    im.add_argument("--kinds", nargs="+", default=["swap", "snap", "garbage"], help="bvh: wrong-frame kinds")
    im.add_argument("--jitter", type=float, default=1.0, help="bvh: jitter scale (0 = none)")
    im.add_argument("--bone-wobble", type=float, default=1.0, help="bvh: bone-length wobble scale (0 = none)")
    im.add_argument("--keep-reference", action="store_true", help="bvh: keep the converter's T-pose frame")
    im.set_defaults(func=_import)

    # other steps add bag verbs (``bag render``, ``bag export``) through ``register_bag(sub)``
    for name in BAG_VERB_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as e:
            if e.name and name.startswith(e.name):
                continue
            raise
        module.register_bag(sub)


def _record(args) -> int:
    from nodes.bag.record_node import RecordNode
    from nodes.errors import UserError
    if not args.all and not args.topics:
        raise UserError("bag record: give TOPIC… or -a for every topic")
    if args.all and args.topics:
        raise UserError("bag record: give either TOPIC… or -a, not both")
    params = dict(output=args.output, topics=args.topics, exclude=args.exclude, queue=args.queue,
                  chunk_size=args.chunk_size, chunk_seconds=args.chunk_seconds, compression=args.compression)
    return RecordNode(name=args.name, params=params, node_type="record").run()


def _play(args) -> int:
    from nodes.bag.replay_node import ReplayNode
    params = dict(bag=args.bag, rate=args.rate, loop=args.loop, start=args.start, topics=args.topics,
                  fast=args.fast, pace_on=args.pace_on, window=args.window, wait_for=args.wait_for,
                  wait_timeout=args.wait_timeout, restamp=args.restamp, progress=not args.no_progress,
                  allow_truncated=args.allow_truncated)
    return ReplayNode(name=args.name, params=params, node_type="replay").run()


def _info(args) -> int:
    from nodes.bag.info import bag_info, format_info
    from nodes.paths import resolve
    info = bag_info(resolve(args.bag, "bag"), allow_truncated=args.allow_truncated)
    if args.json:
        print(json.dumps({
            "path": str(info.path), "size": info.size, "closed": info.closed, "truncated_at": info.truncated_at,
            "duration": info.duration, "messages": info.count, "gaps": info.gaps,
            "topics": {t.topic: {"type": t.type_name, "count": t.count, "rate_hz": t.rate_hz, "gaps": t.gaps,
                                 "latched": t.latched} for t in info.topics.values()},
            "metadata": info.metadata}, indent=1))
    else:
        print(format_info(info))
    return 0


def _import(args) -> int:
    import time

    from nodes.bag.importers import import_file
    from nodes.paths import resolve
    path = resolve(args.input, "input file")
    if args.start is None:
        args.start = round(time.time(), 3)
    if args.format == "bvh":
        opts = dict(rate_hz=args.rate_hz, seed=args.seed, wrong_frame_rate=args.wrong_frame_rate,
                    kinds=tuple(args.kinds), keep_reference=args.keep_reference, start=args.start,
                    jitter=args.jitter, bone_wobble=args.bone_wobble)
    elif args.format == "cad60":
        opts = dict(start=args.start, mirror=args.mirror)
    else:
        opts = dict(start=args.start, hand=args.hand, foot=args.foot)
    summary = import_file(args.format, path, args.output, **opts)
    print(f"{args.output}: {summary['frames']} frames from {summary['source_frames']} in {path}"
          + "".join(f", {k} {v}" for k, v in summary.items()
                    if k in ("duplicates", "skipped_frames", "wrong_frames", "downsample_step") and v not in ("", "0")))
    return 0

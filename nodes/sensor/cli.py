"""``depthpuppet oni record | convert | info | repair | devices`` (wired into ``nodes/cli.py``)."""

from __future__ import annotations

import argparse
import json
import logging
import math
import struct


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("oni", help="OpenNI2 devices and .oni recordings: record, convert to a bag, inspect")
    sub = p.add_subparsers(dest="oni_cmd", required=True, metavar="record|convert|info|repair|devices")

    r = sub.add_parser("record", help="record a device's depth (and colour) to an .oni file with OpenNI2")
    r.add_argument("-o", "--output", required=True, help="the .oni file to write")
    r.add_argument("--uri", default="", help="device: '' (any), 'dummy', or a URI from 'oni devices'")
    r.add_argument("-n", "--frames", type=int, default=300, help="depth frames to record (default 300)")
    r.add_argument("--color", action="store_true", help="record the colour stream too")
    r.add_argument("--no-progress", action="store_true")
    r.set_defaults(func=_record)

    c = sub.add_parser("convert", help="convert an .oni recording to an MCAP bag of /depth (and /color)")
    c.add_argument("input", help=".oni file")
    c.add_argument("-o", "--output", required=True, help="the .mcap bag to write")
    c.add_argument("--no-color", action="store_true", help="leave the colour stream out")
    c.add_argument("--start", type=float, default=None,
                   help="stamp of the first frame, s since the epoch (default: file time minus duration)")
    c.add_argument("--no-progress", action="store_true")
    c.set_defaults(func=_convert)

    i = sub.add_parser("info", help="streams, modes, frame counts and playability of an .oni file")
    i.add_argument("input", help=".oni file")
    i.add_argument("--json", action="store_true", help="machine-readable output")
    i.set_defaults(func=_info)

    f = sub.add_parser("repair", help="make a recording playable by OpenNI2 (adds the missing cropping property)")
    f.add_argument("input", help=".oni file")
    f.add_argument("-o", "--output", default=None, help="write here (default: repair in place)")
    f.set_defaults(func=_repair)

    d = sub.add_parser("devices", help="list the OpenNI2 devices connected now")
    d.set_defaults(func=_devices)


def _log() -> logging.Logger:
    log = logging.getLogger("depthpuppet.oni")
    if not log.handlers:
        h = logging.StreamHandler()
        h.setFormatter(logging.Formatter("[oni] %(levelname)s %(message)s"))
        log.addHandler(h)
        log.propagate = False
    return log


def _record(args) -> int:
    from .recording import record_oni
    s = record_oni(args.uri, args.output, args.frames, color=args.color, progress=not args.no_progress, log=_log())
    counts = ", ".join(f"{n} {k}" for k, n in s["frames"].items())
    print(f"wrote {s['file']}: {counts} frames" + (" (added the cropping property OpenNI2's player needs)"
                                                    if s["repaired"] else ""))
    return 0


def _convert(args) -> int:
    from .recording import oni_to_bag
    s = oni_to_bag(args.input, args.output, color=not args.no_color, start=args.start,
                   progress=not args.no_progress, log=_log())
    counts = ", ".join(f"{n} /{k}" for k, n in s["frames"].items())
    print(f"wrote {s['bag']}: {counts}")
    if s["missing"]:
        print(f"warning: OpenNI2 did not deliver {s['missing']} frame(s) the file announces")
        return 1
    return 0


def _info(args) -> int:
    from .oni_file import inspect
    info = inspect(args.input)
    streams = []
    for s in info.streams.values():
        mode = s.resolution
        span = s.timestamps_us if s.timestamps_us and s.timestamps_us[1] < 2**63 else None
        fov = s.properties.get("xnFOV")
        streams.append({
            "node": s.node, "name": s.name, "kind": s.kind, "codec": s.codec,
            "frames": s.data_records, "frames_announced": s.frames,
            "mode": f"{mode[0]}x{mode[1]}@{mode[2]}" if mode else None,
            "duration_s": round((span[1] - span[0]) * 1e-6, 3) if span else None,
            "fov_deg": [round(math.degrees(v), 2) for v in struct.unpack("<dd", fov)] if fov and len(fov) == 16 else None,
            "playable": s.has_cropping,
        })
    if args.json:
        print(json.dumps({"file": str(info.path), "version": ".".join(map(str, info.version)),
                          "complete": info.complete, "playable": info.playable, "streams": streams}, indent=2))
        return 0
    print(f"{info.path}: ONI {'.'.join(map(str, info.version))}, {'complete' if info.complete else 'NOT closed (no end record)'}")
    for s in streams:
        duration = "" if s["duration_s"] is None else f", {s['duration_s']} s"
        broken = "" if s["playable"] else "  NOT playable by OpenNI2 (no cropping property): run oni repair"
        print(f"  {s['name']:6} {s['kind']:5} {s['mode'] or '?':>12}  {s['frames']} frames{duration}"
              f"  codec {s['codec']}  fov {s['fov_deg'] or 'not recorded'}{broken}")
    return 0


def _repair(args) -> int:
    from .oni_file import repair
    fixed = repair(args.input, args.output)
    target = args.output or args.input
    if fixed:
        print(f"wrote {target}: added the cropping property to stream(s) {', '.join(fixed)}")
    else:
        print(f"{args.input}: nothing to repair" + (f"; copied to {target}" if args.output else ""))
    return 0


def _devices(args) -> int:
    from . import library
    from .device import list_devices
    uris = library.call(list_devices)
    for u in uris:
        print(u)
    if not uris:
        print("no OpenNI2 device connected (the Dummy device is always available as uri=dummy)")
    return 0

"""``depthpuppet bag render CLIP -o OUT.mcap``: a clip rendered through the simulated Kinect v1.

Wired into ``depthpuppet bag`` by :func:`register_bag` (``nodes/bag/cli.py`` calls it). The bag
holds ``/depth`` (DepthImage), ``/depth/labels`` (LabelImage), ``/skeleton/truth`` (Skeleton, the
body's joints in the camera frame) per frame and ``/floor`` (FloorPlane, latched), stamps from
``--start`` at the clip's rate (``log_time`` = stamp), and a ``depthpuppet.render`` metadata record
with every setting — so ``bag info`` describes it and the ``replay`` node plays it as a sensor.
"""

from __future__ import annotations

import argparse
import sys

RENDER_METADATA = "depthpuppet.render"


def register_bag(sub: argparse._SubParsersAction) -> None:
    from .body import WEIGHTS
    from .camera import RESOLUTIONS
    r = sub.add_parser("render", help="render a clip (BVH, or bag with /pose or /skeleton) to simulated Kinect depth")
    r.add_argument("clip", help="BVH file, or MCAP bag with /pose (of the body's rig) or /skeleton(/truth)")
    r.add_argument("-o", "--output", required=True, help="bag to write (.mcap)")
    r.add_argument("--body", default="rigs/makehuman/rig.yaml", help="rig of the body to render")
    r.add_argument("--resolution", default="320x240", choices=tuple(RESOLUTIONS))
    r.add_argument("--seed", type=int, default=0, help="sensor-noise seed")
    r.add_argument("--rate", type=float, default=30.0, help="frames per second (default 30)")
    r.add_argument("--distance", type=float, default=2.8, help="performer's mean distance from the camera (m)")
    r.add_argument("--play-area", type=float, default=0.5,
                   help="keep the clip's slow travel within this many m of that spot (0 = as captured)")
    r.add_argument("--camera-height", type=float, default=1.0, help="camera above the floor (m)")
    r.add_argument("--camera-pitch", type=float, default=3.0, help="camera tilt down (degrees)")
    r.add_argument("--wall-gap", type=float, default=1.5, help="back wall behind the performer (m); 0 = none")
    r.add_argument("--sensor-model", choices=("kinect", "ideal"), default="kinect")
    r.add_argument("--weights", choices=WEIGHTS, default="auto", help="skin weights")
    r.add_argument("--start", type=float, default=0.0, help="stamp of the first frame (s since the epoch)")
    r.add_argument("--frames", type=int, default=0, help="render only the first N frames (0 = all)")
    r.add_argument("--no-progress", action="store_true")
    r.set_defaults(func=_render)


def _render(args) -> int:
    import math

    import numpy as np
    from threadpoolctl import threadpool_limits
    from tqdm import tqdm

    import messages as msg
    from nodes.bag.bagfile import BagWriter
    from nodes.errors import UserError
    from nodes.paths import resolve

    from .body_parts import LEGEND
    from .camera import KinectV1
    from .render import Artifacts
    from .simulate import Simulator

    threadpool_limits(1)
    if not (math.isfinite(args.rate) and 0 < args.rate <= 1000):
        raise UserError(f"bag render: --rate: expected 0 < rate <= 1000 Hz, got {args.rate}")
    if args.frames < 0:
        raise UserError(f"bag render: --frames: expected 0 (all) or more, got {args.frames}")
    clip = resolve(args.clip, "clip")
    camera = KinectV1.create(args.resolution, height=args.camera_height, pitch_deg=args.camera_pitch)
    sim = Simulator(clip, args.body, camera, seed=args.seed, rate=args.rate, distance=args.distance,
                    play_area=args.play_area or None,
                    wall_gap=args.wall_gap if args.wall_gap > 0 else None,
                    artifacts=Artifacts() if args.sensor_model == "kinect" else Artifacts.none())
    n = len(sim) if args.frames == 0 else min(args.frames, len(sim))
    legend = list(LEGEND)
    ones = np.ones(15, dtype=np.float32)
    normal, offset = sim.floor_plane()
    ms = []
    with BagWriter(args.output) as bag:
        bag.add("/floor", msg.FloorPlane(normal=normal.astype(np.float32), offset=offset, confidence=1.0,
                                         source="sim", stamp=args.start), latched=True)
        bar = tqdm(total=n, unit="frame", desc="render", disable=args.no_progress or None, file=sys.stderr)
        for i in range(n):
            f = sim.frame(i)
            stamp = args.start + i / args.rate
            bag.add("/depth", msg.DepthImage(depth=f.depth, fx=camera.fx, fy=camera.fy, cx=camera.cx, cy=camera.cy,
                                             stamp=stamp))
            bag.add("/depth/labels", msg.LabelImage(labels=f.labels, legend=legend, stamp=stamp))
            bag.add("/skeleton/truth", msg.Skeleton(positions=f.truth.astype(np.float32), confidence=ones, stamp=stamp))
            ms.append(f.timings_ms["total"])
            bar.update()
        bar.close()
        bag.add_metadata(RENDER_METADATA, {
            "source": str(clip), "source_kind": sim.motion.kind, "source_frames": sim.motion.source_frames,
            "body": sim.body.name, "body_rig": str(sim.body.rig.path), "weights": sim.body.weights_method,
            "frames": n, "rate_hz": args.rate, "resolution": camera.resolution, "fx": camera.fx, "seed": args.seed,
            "camera_height_m": args.camera_height, "camera_pitch_deg": args.camera_pitch,
            "distance_m": args.distance, "play_area_m": args.play_area, "wall_m": sim.room.wall, "sensor_model": args.sensor_model,
            "labels": ",".join(legend)})
    med = float(np.median(ms)) if ms else 0.0
    print(f"{args.output}: {n} frames of {sim.body.name} performing {clip.name} at {camera.resolution}, "
          f"seed {args.seed} ({med:.1f} ms a frame)")
    return 0

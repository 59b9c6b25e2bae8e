"""The headless viewer's render paths, frame by frame: which draws a 640×480 frame fastest.

    .venv/bin/python tests/benchmarks/bench_viewer.py [--frames 150] [--size 640x480]

Draws the MakeHuman body (13,380 vertices, skinned by DQS through a moving pose), the sensor's and
the rig's stick figures and the floor grid, as the viewer's render process does, through:

* ``raster`` — the software rasteriser (:class:`nodes.viewer.scene.RasterScene`, numba);
* ``filament`` — Open3D's Filament ``OffscreenRenderer`` on Mesa's llvmpipe
  (:class:`nodes.viewer.scene.CharacterScene`: the character's geometry is replaced every frame;
  Open3D 0.19's ``Scene.update_geometry`` only updates point clouds — on a triangle mesh it raises
  ``IndexError: _Map_base::at`` — so a buffer update is not available to it).

Each runs in its own process (Filament allows one renderer per process), at normal priority (the
viewer renders at idle priority: this measures what a frame costs, not what the machine's other
users leave over). Per frame: "draw" (vertices in, picture out), "write" (readout, PNG and index
through :class:`nodes.viewer.output.FrameWriter`), and the frame rate both give back to back.
The viewer overlaps writing a frame with drawing the next, so its ceiling lies between
1000/(draw + write) and 1000/max(draw, write). Timings on a shared machine are noisy: the median
and the 10–90 % range are printed with the load average.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))


def measure(renderer: str, frames: int, width: int, height: int) -> dict:
    """Draw and write ``frames`` frames with one renderer; per-frame times in ms."""
    from scipy.spatial.transform import Rotation

    from nodes.rig import load_rig
    from nodes.rig.forward_kinematics import global_rotations_positions, skinning_matrices
    from nodes.skin.dqs import DualQuaternionSkinner
    from nodes.skin.rig_weights import rig_weights
    from nodes.viewer.output import FrameWriter, draw_readout
    from nodes.viewer.scene import CharacterScene, RasterScene

    rig = load_rig(REPO / "rigs" / "makehuman" / "rig.yaml")
    sw = rig_weights(rig, "heat")
    skin = DualQuaternionSkinner(sw.vertices.astype(np.float32), sw.indices, sw.weights, rig.n_joints)
    t0 = time.perf_counter()
    scene = RasterScene(width, height) if renderer == "raster" else CharacterScene(width, height)
    scene.set_topology(sw.faces, sw.vertices)
    start_s = time.perf_counter() - t0
    rng = np.random.default_rng(0)
    axes = rng.normal(size=(rig.n_joints, 3))
    sensor = np.array([[0, 0.7, 2], [0, 0.5, 2], [0.2, 0.5, 2], [-0.2, 0.5, 2], [0.3, 0.2, 2], [-0.3, 0.2, 2],
                       [0.3, 0.0, 2], [-0.3, 0.0, 2], [0, 0.2, 2], [0.1, 0.0, 2], [-0.1, 0.0, 2], [0.1, -0.4, 2],
                       [-0.1, -0.4, 2], [0.1, -0.8, 2], [-0.1, -0.8, 2]], dtype=float)
    draw, write = [], []
    with tempfile.TemporaryDirectory(prefix="bench_viewer_") as tmp:
        writer = FrameWriter(tmp, gif=True)
        for i in range(frames):
            q = Rotation.from_rotvec(0.4 * np.sin(i / 9.0) * axes).as_quat(scalar_first=True)
            root = np.array([0.3 * np.sin(i / 20.0), 0.0, 0.0])
            vertices, _ = skin(skinning_matrices(rig.parents, rig.rest_positions, q, root))
            _, joints = global_rotations_positions(rig.parents, rig.rest_positions, q, root)
            t = time.perf_counter()
            scene.set_vertices(vertices)
            scene.set_sensor_skeleton(sensor + [0.0, 0.05 * np.sin(i / 7.0), 0.0])
            scene.set_rig_skeleton(joints, rig.parents)
            image, view, projection = scene.render()
            t1 = time.perf_counter()
            writer.write(draw_readout(image, ["/mesh  30.0 Hz   latency   4.1 ms (p99 9.0)",
                                              f"frame {i}   drawn 30.0 fps   dropped 0   render 3 ms"]),
                         {"stamp": i / 30.0, "seq": i, "view": view.tolist(), "projection": projection.tolist()})
            t2 = time.perf_counter()
            draw.append((t1 - t) * 1e3)
            write.append((t2 - t1) * 1e3)
        writer.finish()
    skip = min(5, frames // 10)  # the first frames warm caches (and Filament's shaders)
    return {"renderer": renderer, "start_s": start_s, "draw": draw[skip:], "write": write[skip:]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--frames", type=int, default=150)
    ap.add_argument("--size", default="640x480")
    ap.add_argument("--renderers", default="raster,filament")
    ap.add_argument("--child", default="", help=argparse.SUPPRESS)
    args = ap.parse_args()
    width, height = (int(x) for x in args.size.split("x"))
    if args.child:
        from threadpoolctl import threadpool_limits
        with threadpool_limits(1):
            print(json.dumps(measure(args.child, args.frames, width, height)))
        return 0
    print(f"machine: {platform.node()} {platform.machine()}, {os.cpu_count()} cores (shared), "
          f"load average {os.getloadavg()[0]:.1f}; Python {platform.python_version()}")
    print(f"MakeHuman body (13,380 vertices) + 2 stick figures + floor grid, {width}x{height}, {args.frames} frames\n")
    header = f"{'renderer':<10} {'start s':>8} {'draw ms':>22} {'write ms':>22} {'fps serial':>11} {'fps overlapped':>15} {'load':>5}"
    print(header)
    print("-" * len(header))
    env = dict(os.environ)
    for renderer in args.renderers.split(","):
        out = subprocess.run([sys.executable, __file__, "--child", renderer, "--frames", str(args.frames),
                              "--size", args.size], capture_output=True, text=True, env=env, cwd=REPO)
        line = next((x for x in out.stdout.splitlines() if x.startswith("{")), None)
        if line is None:
            print(f"{renderer:<10} failed:\n{out.stderr[-2000:]}")
            continue
        r = json.loads(line)
        d, w = np.asarray(r["draw"]), np.asarray(r["write"])

        def spread(a):
            return f"{np.median(a):6.2f} ({np.percentile(a, 10):.1f}-{np.percentile(a, 90):.1f})"
        serial = 1000 / np.median(d + w)
        overlapped = 1000 / max(np.median(d), np.median(w))
        print(f"{renderer:<10} {r['start_s']:>8.2f} {spread(d):>22} {spread(w):>22} {serial:>11.1f} {overlapped:>15.1f}"
              f" {os.getloadavg()[0]:>5.1f}")
    print("\ntarget: the viewer draws >= 28 of 30 frames a second at 640x480 (33 ms a frame, idle priority)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

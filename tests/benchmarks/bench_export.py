"""Export costs: the offline verb on the demo take, the live node's cost per /pose, GLB checkpoints.

    .venv/bin/python tests/benchmarks/bench_export.py

* offline: ``depthpuppet export`` of ``launch/demo_take.mcap`` (249 /skeleton frames) in-process,
  split into its stages (bag + clean → retarget → filter chain, BVH, GLB), 5 runs;
* live: :meth:`TakeWriter.add` per pose (Euler conversion, one BVH line written and flushed, the
  header count rewritten) — what the export node spends per /pose, against the 33 ms of a frame;
* checkpoint: rewriting the GLB (13,380-vertex MakeHuman mesh + clip) after 1 and 10 minutes of a
  30 Hz take — the pause of the node's loop every ``checkpoint`` seconds (poses queue meanwhile).

Prints medians and spreads (min–max) and the load average: timings on a shared machine are noisy.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from nodes.export.cli import chain_settings  # noqa: E402
from nodes.export.take import read_take  # noqa: E402
from nodes.export.take_writer import TakeWriter  # noqa: E402
from nodes.rig import load_rig  # noqa: E402


def stats(xs) -> str:
    xs = np.asarray(xs)
    return f"median {np.median(xs):8.2f}  (min {xs.min():.2f}, max {xs.max():.2f})"


def main() -> None:
    from threadpoolctl import threadpool_limits
    threadpool_limits(1)
    os.chdir(REPO)
    rig = load_rig("rigs/makehuman/rig.yaml")
    stages, _ = chain_settings("launch/demo.yaml", [])
    tmp = Path(tempfile.mkdtemp(prefix="bench_export_"))
    print(f"load average before: {os.getloadavg()}")

    chain_ms, bvh_ms, glb_ms = [], [], []
    for _ in range(5):
        t0 = time.perf_counter()
        take = read_take("launch/demo_take.mcap", rig, clean=stages["clean"], retarget=stages["retarget"],
                         filter=stages["filter"])
        t1 = time.perf_counter()
        w = TakeWriter(rig, bvh=tmp / "b.bvh", units="m", period=take.frame_time)
        for t in range(take.n_frames):
            w.add(take.stamps[t], take.rotations[t], take.root_translations[t])
        w.close()
        t2 = time.perf_counter()
        g = TakeWriter(rig, gltf=tmp / "g.glb", period=take.frame_time)
        for t in range(take.n_frames):
            g.add(take.stamps[t], take.rotations[t], take.root_translations[t])
        g.close()
        t3 = time.perf_counter()
        chain_ms.append((t1 - t0) * 1e3)
        bvh_ms.append((t2 - t1) * 1e3)
        glb_ms.append((t3 - t2) * 1e3)
    T = take.n_frames
    print(f"\noffline, demo take ({T} frames, 8.3 s), ms:")
    print(f"  bag + clean → retarget → filter  {stats(chain_ms)}   ({T / np.median(chain_ms) * 1e3:.0f} frames/s)")
    print(f"  BVH ({T} frames)                {stats(bvh_ms)}")
    print(f"  GLB (mesh, weights, clip)        {stats(glb_ms)}")

    # live: per-pose cost of the node's writer
    rng = np.random.default_rng(0)
    n = 3000
    q = np.tile(take.rotations, (n // T + 1, 1, 1))[:n]
    tr = np.tile(take.root_translations, (n // T + 1, 1))[:n]
    w = TakeWriter(rig, bvh=tmp / "live.bvh")
    per = []
    for t in range(n):
        t0 = time.perf_counter()
        w.add(1000.0 + t / 30, q[t], tr[t] + rng.normal(0, 1e-3, 3))
        per.append((time.perf_counter() - t0) * 1e3)
    w.close()
    per = np.asarray(per)
    print(f"\nlive, per /pose (BVH line + flush + header count), {n} poses, ms: median {np.median(per):.3f}, "
          f"p99 {np.percentile(per, 99):.3f}, max {per.max():.3f}  (budget 33.3)")

    for minutes in (1, 10):
        frames = minutes * 60 * 30
        g = TakeWriter(rig, gltf=tmp / f"c{minutes}.glb")
        for t in range(frames):
            k = t % T
            g.add(1000.0 + t / 30, take.rotations[k], take.root_translations[k])
        times = []
        for _ in range(3):
            g._gltf_frames = 0
            t0 = time.perf_counter()
            g.checkpoint()
            times.append((time.perf_counter() - t0) * 1e3)
        size = (tmp / f"c{minutes}.glb").stat().st_size / 1e6
        print(f"GLB checkpoint after {minutes:2d} min ({frames} frames, {size:.1f} MB), ms: {stats(times)}")
    print(f"\nload average after: {os.getloadavg()}  (2 cores shared; timings are noisy)")


if __name__ == "__main__":
    main()

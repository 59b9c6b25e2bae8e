"""Depth simulator benchmarks:

1. per-frame cost (skinning, raster, composite, IR shadow, dropouts, noise; CPU and wall ms, median
   and p95) at 320×240 and 640×480, every clip in ../shared/data/mocap, MakeHuman and RiggedFigure;
2. the ``depth_sim`` node as a real process: the /depth rate a subscriber sees (target 30 Hz at
   320×240) and the node's own frame_ms diagnostics;
3. rendered depth next to the 12 real Kinect v1 frames of ../shared/data/depth/skeltrack: holes
   inside the silhouette, frayed edges, flying pixels at the silhouette, depth levels at ~1.2 m,
   local noise — the same statistics on both (the real frames have their background removed by a
   depth threshold, so the rendered ones keep only the body's pixels for the comparison).

Run:  .venv/bin/python tests/benchmarks/bench_depth_sim.py [--frames 60] [--node-seconds 15] [--skip-node]
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))
os.chdir(REPO)

from threadpoolctl import threadpool_limits  # noqa: E402

threadpool_limits(1)

import messages as msg  # noqa: E402
from nodes.depth_sim import KinectV1, Simulator, body_parts  # noqa: E402

DATA = REPO / ".." / "shared" / "data"
BODIES = ("rigs/makehuman/rig.yaml", "rigs/riggedfigure/rig.yaml")
STAGES = ("skin", "raster", "composite", "shadow", "dropouts", "noise", "total")


def load() -> str:
    return "load average " + " ".join(f"{x:.2f}" for x in os.getloadavg())


def cost(frames_per_clip: int) -> None:
    clips = sorted((DATA / "mocap").rglob("*.bvh"))
    print(f"## 1. per-frame cost ({len(clips)} clips × {len(BODIES)} bodies, first {frames_per_clip} frames each; "
          f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, {load()})")
    for res in ("320x240", "640x480"):
        rows: dict[str, list] = {k: [] for k in STAGES}
        cpu, wall = [], []
        for body in BODIES:
            for clip in clips:
                sim = Simulator(clip, body, KinectV1.create(res), seed=1)
                sim.frame(0)
                for i in range(1, min(len(sim), frames_per_clip + 1)):
                    c0, w0 = time.process_time(), time.perf_counter()
                    f = sim.frame(i)
                    cpu.append((time.process_time() - c0) * 1e3)
                    wall.append((time.perf_counter() - w0) * 1e3)
                    for k in STAGES:
                        rows[k].append(f.timings_ms[k])
        stages = ", ".join(f"{k} {np.median(v):.2f}" for k, v in rows.items())
        print(f"{res}: {len(cpu)} frames; CPU ms median {np.median(cpu):.2f} p95 {np.percentile(cpu, 95):.2f}; "
              f"wall ms median {np.median(wall):.2f} p95 {np.percentile(wall, 95):.2f}; stages (wall median ms): {stages}")
    print(f"({load()} after)")


def node_rate(seconds: float) -> None:
    from nodes.runtime.testing import TopicProbe, spawn
    clip = DATA / "mocap" / "cmu" / "08_09.bvh"
    print(f"## 2. depth_sim node, 320x240, {seconds:.0f} s ({load()})")
    with TopicProbe("/depth", msg.DepthImage) as depth, TopicProbe("/diagnostics", msg.Diagnostics) as diag:
        with spawn(["depthpuppet", "run", "depth_sim", "-p", f"clip={clip}"]) as node:
            depth.wait_for(5, timeout=120)
            n0, t0 = len(depth.received), time.monotonic()
            time.sleep(seconds)
            n1, t1 = len(depth.received), time.monotonic()
            stats = [m.stats for m in diag.received if m.node == "depth_sim"]
            node.kill()
    stamps = np.array([m.stamp for m in depth.received[n0:n1]])
    gaps = np.diff(stamps)
    print(f"/depth received {(n1 - n0) / (t1 - t0):.2f} Hz; stamp steps median {np.median(gaps) * 1e3:.1f} ms, "
          f"max {gaps.max() * 1e3:.1f} ms; node skipped {stats[-1].get('skipped')} frames in all; "
          f"frame_ms {stats[-1].get('frame_ms')} ({load()})")


# ------------------------------------------------------------------ 3. real vs rendered
def depth_stats(depth: np.ndarray) -> dict:
    """Edge and hole statistics of a person-only depth frame (0 = no data)."""
    from scipy import ndimage
    mask = depth > 0
    # the person: the largest connected blob (the real frames may hold a second person)
    lab, n = ndimage.label(mask)
    if n == 0:
        return {}
    sizes = ndimage.sum(mask, lab, range(1, n + 1))
    person = lab == (1 + int(np.argmax(sizes)))
    filled = ndimage.binary_fill_holes(ndimage.binary_closing(person, iterations=2))
    area = filled.sum()
    holes = (filled & ~mask).sum() / area
    boundary = person & ~ndimage.binary_erosion(person)
    smooth = ndimage.binary_opening(ndimage.binary_closing(person, iterations=2), iterations=2)
    smooth_boundary = smooth & ~ndimage.binary_erosion(smooth)
    z = depth.astype(np.float64)
    med = ndimage.median_filter(np.where(person, z, np.nan), size=5, mode="nearest")
    interior = ndimage.binary_erosion(person, iterations=3)
    resid = (z - med)[interior & np.isfinite(med)]
    # flying pixels: boundary pixels more than 5 cm from the median of their 5×5 body neighbourhood
    flying = np.abs(z - med)[boundary & np.isfinite(med)] > 50
    near = np.unique(depth[person & (depth > 1000) & (depth < 1400)])
    return {"px": int(person.sum()), "holes_%": 100 * holes,
            "edge_roughness": boundary.sum() / max(smooth_boundary.sum(), 1),
            "flying_%": 100 * float(flying.mean()) if flying.size else 0.0,
            "levels_1-1.4m": len(near),
            "step_mm_1.2m": float(np.median(np.diff(near[(near > 1150) & (near < 1250)]))) if len(near) > 4 else float("nan"),
            "local_std_mm": float(np.std(resid[np.abs(resid) < 100])) if resid.size else float("nan")}


def skeltrack() -> None:
    files = sorted((DATA / "depth" / "skeltrack").glob("depth-data-*"))
    print(f"## 3. rendered vs real Kinect v1 (skeltrack, {len(files)} frames, 640x480)")
    print("(holes: no data inside the filled silhouette; edge_roughness: silhouette boundary length / that of its "
          "morphologically smoothed self; flying: boundary pixels > 5 cm off their 5x5 body median; levels and "
          "step: distinct depths; local_std: interior depth minus its 5x5 median)")
    real = [depth_stats(np.fromfile(f, "<u2").reshape(480, 640)) for f in files]
    rendered = []
    for seed, clip in enumerate(sorted((DATA / "mocap").rglob("*.bvh"))):
        # waist up at ~1.3 m like the skeltrack subject: camera at chest height, performer close;
        # frames with the performer 1.1-1.6 m away, background removed by a depth threshold as
        # the skeltrack recorder did
        sim = Simulator(clip, BODIES[0], KinectV1.create("640x480", height=1.3, pitch_deg=0.0), seed=seed,
                        distance=1.3, wall_gap=2.0)
        pelvis_z = sim.truth_world[:, 8, 2]
        near = np.flatnonzero((pelvis_z > 1.1) & (pelvis_z < 1.6))
        for i in near[:: max(1, len(near) // 2)][:2]:
            f = sim.frame(int(i))
            rendered.append(depth_stats(np.where(f.depth < 2500, f.depth, 0)))
    keys = [k for k in real[0] if k != "px"]
    print(f"statistic            real median [min..max]        rendered ({len(rendered)} frames) median [min..max]")
    for k in keys:
        a = np.array([r[k] for r in real if r], float)
        b = np.array([r[k] for r in rendered if r], float)
        print(f"{k:18s}  {np.nanmedian(a):8.2f} [{np.nanmin(a):.2f}..{np.nanmax(a):.2f}]"
              f"      {np.nanmedian(b):8.2f} [{np.nanmin(b):.2f}..{np.nanmax(b):.2f}]")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=60, help="frames per clip and body in part 1")
    ap.add_argument("--node-seconds", type=float, default=15.0)
    ap.add_argument("--skip-node", action="store_true")
    ap.add_argument("--only", choices=("cost", "node", "skeltrack"))
    a = ap.parse_args()
    if not DATA.is_dir():
        sys.exit(f"{DATA}: the shared data is needed")
    if a.only in (None, "skeltrack"):
        skeltrack()
    if a.only in (None, "cost"):
        cost(a.frames)
    if a.only in (None, "node") and not a.skip_node:
        node_rate(a.node_seconds)


if __name__ == "__main__":
    main()

"""Benchmark: retarget time per frame (target ≤ 0.3 ms) and forward kinematics (≤ 0.1 ms).

Run: ``.venv/bin/python tests/benchmarks/bench_retarget.py`` (from the repo root). Needs
``../shared/data`` (CMU 131_01 and CAD-60 0512164529); prints a table with the median and the
spread (p10–p90) of per-frame wall time over several passes, and the machine.
"""

from __future__ import annotations

import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from nodes.bag.bvh import bvh_positions_nite15, read_bvh  # noqa: E402
from nodes.rig.forward_kinematics import global_transforms, skinning_matrices  # noqa: E402
from nodes.retarget import Retargeter  # noqa: E402
from nodes.rig import load_rig  # noqa: E402

DATA = REPO / ".." / "shared" / "data"


def per_frame(fn, frames, passes: int = 5) -> np.ndarray:
    times = []
    for _ in range(passes):
        for f in frames:
            t0 = time.perf_counter()
            fn(f)
            times.append(time.perf_counter() - t0)
    return np.array(times) * 1e3


def row(name, ms):
    print(f"| {name:44s} | {np.median(ms):7.3f} | {np.percentile(ms, 10):6.3f}–{np.percentile(ms, 90):6.3f} | {len(ms):6d} |")


def main() -> int:
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"load {os.getloadavg()[0]:.1f}, Python {platform.python_version()}, numpy {np.__version__}")
    print("| what | median ms | p10–p90 ms | samples |\n|---|---|---|---|")
    clip = read_bvh(DATA / "mocap" / "cmu" / "131_01.bvh")
    P = bvh_positions_nite15(clip)[:600]
    inputs = {"CMU 131_01 (exact)": (P, None, np.arange(len(P)) * clip.frame_time)}
    try:
        from nodes.bag.datasets import read_cad60
        take = read_cad60(DATA / "kinect" / "CAD60" / "0512164529.txt")
        inputs["CAD-60 0512164529 (real Kinect)"] = (take.positions[:600].astype(np.float64),
                                                     take.confidence[:600], take.stamps[:600])
    except Exception as exc:  # the importer is another area's; the bench still runs without it
        print(f"(CAD-60 skipped: {exc})")
    for rig_name in ("makehuman", "riggedfigure"):
        rig = load_rig(REPO / "rigs" / rig_name / "rig.yaml")
        for method in ("absolute", "paper"):
            for label, (pos, conf, stamps) in inputs.items():
                rt = Retargeter(rig, method)

                def step(t, rt=rt, pos=pos, conf=conf, stamps=stamps):
                    rt.step(pos[t], None if conf is None else conf[t], stamps[t])
                row(f"retarget {method}, {rig_name} ({rig.n_joints} j), {label}",
                    per_frame(step, range(len(pos)), passes=3))
    rig = load_rig(REPO / "rigs" / "makehuman" / "rig.yaml")
    q = np.tile([1.0, 0.0, 0.0, 0.0], (rig.n_joints, 1))
    q[:, 1:] = np.random.default_rng(0).normal(scale=0.2, size=(rig.n_joints, 3))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    row(f"FK global_transforms, {rig.n_joints} joints", per_frame(
        lambda _: global_transforms(rig.parents, rig.rest_positions, q, np.zeros(3)), range(2000), 1))
    row(f"FK skinning_matrices, {rig.n_joints} joints", per_frame(
        lambda _: skinning_matrices(rig.parents, rig.rest_positions, q, np.zeros(3)), range(2000), 1))
    a, b = np.random.rand(4, 3), np.random.rand(4, 3)
    row("reference: one small numpy add (4×3), µs→ms×1000", per_frame(lambda _: a + b, range(20000), 1) * 1000)
    print("Timings are noisy on a shared 2-core machine (see 'load' above); the reference row shows how\n"
          "slow the machine is right now (an idle core does the add in ~0.35 µs).")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

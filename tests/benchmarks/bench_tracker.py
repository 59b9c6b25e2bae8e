"""Benchmark of the depth-only tracker on simulated Kinect v1 depth of every mocap clip.

    .venv/bin/python tests/benchmarks/bench_tracker.py --out out/bench_tracker

Every clip in ../shared/data/mocap is rendered by the depth simulator (``nodes.depth_sim``) with
``--body`` (default RiggedFigure; the tracker's body model is generic anthropometry, built from no
character; development used the MakeHuman body and seeds 1–21) and sensor seeds 5000 + clip index,
which development never used. Scores (the issue's list): share of joints within 10 cm, share of
frames with all 15 within 10 cm, mean per-joint error — per joint, per clip and by motion speed
(mean truth joint speed of the frame) — after a per-joint offset between the body's joint
definition and the tracker's, calibrated on a separate run (``--calibration-clip``, seed 999)
in the tracker's torso frame and reported. Only frames with the whole body in view (every truth
joint inside the image, 0.8–4.5 m) are scored; a frame without a skeleton counts as all joints
wrong. Also: time to recover after a forced loss (the tracker is reset every 3 s; frames until
the mean joint error is below 10 cm again) and the tracker's time per frame (segmentation
included, one thread; wall-clock and process CPU time, median, p95). Writes ``results.json`` and prints a summary.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from messages.joint_sets import NITE15_JOINTS  # noqa: E402
from nodes.tracker.limb_detection import torso_frame  # noqa: E402
from nodes.tracker.skeleton_tracker import SkeletonTracker  # noqa: E402

MOCAP = ROOT.parent / "shared" / "data" / "mocap"
CAL_MAX_MEAN = 0.15     # m: calibration frames (see calibrate)


def in_view(truth: np.ndarray, cam) -> bool:
    z = truth[:, 2]
    if z.min() < 0.8 or z.max() > 4.5:
        return False
    uv = cam.project(truth)
    return bool(np.all((uv[:, 0] >= 0) & (uv[:, 0] < cam.width) & (uv[:, 1] >= 0) & (uv[:, 1] < cam.height_px)))


def run_clip(clip: Path, body: str, seed: int, max_frames: int, reset_every: float | None):
    from nodes.depth_sim import simulate_clip
    from nodes.depth_sim.camera import KinectV1
    cam = KinectV1.create("320x240")
    tracker = SkeletonTracker()
    rows = []
    next_reset = reset_every
    for i, f in enumerate(simulate_clip(clip, body, cam, seed=seed)):
        if max_frames and i >= max_frames:
            break
        forced = False
        if reset_every is not None and f.stamp >= next_reset:
            tracker.reset()          # forced loss
            forced = True
            next_reset += reset_every
        t0, c0 = time.perf_counter(), time.process_time()
        out = tracker.step(f.depth, cam.fx, cam.fy, cam.cx, cam.cy)
        dt, dc = time.perf_counter() - t0, time.process_time() - c0
        rows.append(dict(stamp=f.stamp, truth=f.truth, joints=out.joints, ms=dt * 1e3, cpu_ms=dc * 1e3, state=out.state,
                         forced=forced, view=in_view(f.truth, cam)))
    return rows


def calibrate(rows) -> np.ndarray:
    """(15, 3) median offset truth − tracker in the tracker's torso frame (right, up, back)."""
    # only frames the tracker got roughly right (mean error < 15 cm): a joint definition offset is
    # what is left when the pose is right, not the error of a wrong pose
    d = [torso_frame(r["joints"]) @ (r["truth"] - r["joints"]).T for r in rows
         if r["joints"] is not None and r["view"] and np.linalg.norm(r["truth"] - r["joints"], axis=1).mean() < CAL_MAX_MEAN]
    if not d:
        return np.zeros((15, 3))
    d = np.array(d).transpose(0, 2, 1)                  # (T, 15, 3)
    good = np.linalg.norm(d, axis=2) < 0.25
    return np.array([np.median(d[good[:, j], j], axis=0) if good[:, j].sum() > 10 else np.zeros(3)
                     for j in range(15)])


def corrected(joints, offset):
    return joints + offset @ torso_frame(joints)


def score(rows, offset):
    E, speed = [], []
    prev = None
    for r in rows:
        v = 0.0 if prev is None else float(np.linalg.norm(r["truth"] - prev["truth"], axis=1).mean()
                                            / max(r["stamp"] - prev["stamp"], 1e-3))
        prev = r
        if not r["view"]:
            continue
        e = np.full(15, np.inf) if r["joints"] is None else np.linalg.norm(corrected(r["joints"], offset) - r["truth"], axis=1)
        E.append(e)
        speed.append(v)
    return np.array(E).reshape(-1, 15), np.array(speed)


def summary(E):
    if len(E) == 0:
        return {"frames": 0}
    finite = np.where(np.isfinite(E), E, np.nan)
    return {"frames": int(len(E)), "joints_within_10cm": float(np.mean(E < 0.10)),
            "frames_all15_within_10cm": float(np.mean((E < 0.10).all(axis=1))),
            "mean_joint_error_m": float(np.nanmean(finite)) if np.isfinite(E).any() else None,
            "frames_without_skeleton": float(np.mean(~np.isfinite(E[:, 0])))}


def recovery_times(rows, rate=30.0):
    out = []
    for i, r in enumerate(rows):
        if not r["forced"]:
            continue
        for k in range(i, min(i + 90, len(rows))):
            q = rows[k]
            if q["joints"] is not None and np.linalg.norm(q["joints"] - q["truth"], axis=1).mean() < 0.10:
                out.append((k - i) / rate)
                break
        else:
            out.append(None)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--body", default="rigs/riggedfigure/rig.yaml")
    ap.add_argument("--max-frames", type=int, default=0, help="per clip (0 = all)")
    ap.add_argument("--clips", nargs="*", default=None, help="clip paths (default: every BVH in mocap)")
    ap.add_argument("--calibration-clip", default=str(MOCAP / "cmu_ccrig" / "006_14.bvh"))
    ap.add_argument("--reset-every", type=float, default=3.0, help="forced loss every N s (0 = never)")
    ap.add_argument("--out", default="out/bench_tracker")
    a = ap.parse_args(argv)
    from threadpoolctl import threadpool_limits
    threadpool_limits(1)
    clips = [Path(c) for c in a.clips] if a.clips else sorted(MOCAP.glob("*/*.bvh"))
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    cal_rows = run_clip(Path(a.calibration_clip), a.body, 999, a.max_frames, None)
    offset = calibrate(cal_rows)
    results = {"body": a.body, "load_before": os.getloadavg(), "offset_m": offset.round(4).tolist(), "clips": {}}
    all_E, all_E0, all_v, ms, cpu, rec = [], [], [], [], [], []
    for ci, clip in enumerate(clips):
        rows = run_clip(clip, a.body, 5000 + ci, a.max_frames, a.reset_every or None)
        E, v = score([r for r in rows], offset)
        # forced-loss frames and the second after them are scored too (the tracker must recover)
        name = f"{clip.parent.name}/{clip.name}"
        E0, _ = score(rows, np.zeros((15, 3)))
        results["clips"][name] = {**summary(E), "frames_total": len(rows),
                                  "uncalibrated": summary(E0)}
        all_E0.append(E0)
        all_E.append(E)
        all_v.append(v)
        ms += [r["ms"] for r in rows]
        cpu += [r["cpu_ms"] for r in rows]
        rec += recovery_times(rows)
        print(name, json.dumps(results["clips"][name]), flush=True)
    E, v = np.concatenate(all_E), np.concatenate(all_v)
    results["all"] = summary(E)
    results["all_uncalibrated"] = summary(np.concatenate(all_E0))
    results["calibration_frames"] = int(sum(1 for r in cal_rows if r["joints"] is not None and r["view"] and
                                            np.linalg.norm(r["truth"] - r["joints"], axis=1).mean() < CAL_MAX_MEAN))
    results["per_joint"] = {n: {"within_10cm": float(np.mean(E[:, j] < 0.1)),
                                "mean_m": float(np.nanmean(np.where(np.isfinite(E[:, j]), E[:, j], np.nan)))}
                            for j, n in enumerate(NITE15_JOINTS)}
    bins = [(0, 0.5), (0.5, 1.0), (1.0, 2.0), (2.0, 99)]
    results["by_speed_m_per_s"] = {f"{lo}-{hi}": summary(E[(v >= lo) & (v < hi)]) for lo, hi in bins}
    ok = [r for r in rec if r is not None]
    results["recovery_s"] = {"forced_losses": len(rec), "recovered_within_3s": len(ok),
                             "median": float(np.median(ok)) if ok else None,
                             "p90": float(np.percentile(ok, 90)) if ok else None}
    ms = np.array(ms)
    results["time_per_frame_ms"] = {"median": float(np.median(ms)), "p95": float(np.percentile(ms, 95)),
                                    "fps_median": float(1000 / np.median(ms)),
                                    # CPU time of the process: less inflated by other processes on a loaded machine
                                    "cpu_median": float(np.median(cpu)), "cpu_p95": float(np.percentile(cpu, 95))}
    results["load_after"] = os.getloadavg()
    results["wall_s"] = time.time() - t0
    (out / "results.json").write_text(json.dumps(results, indent=1))
    print(json.dumps({k: results[k] for k in ("all", "all_uncalibrated", "calibration_frames", "by_speed_m_per_s", "recovery_s", "time_per_frame_ms",
                                              "load_before", "load_after")}, indent=1))
    print("per joint:", {n: round(x["within_10cm"], 3) for n, x in results["per_joint"].items()})
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Filter benchmark: outlier precision/recall, error vs truth, lag, jitter at rest, compute time.

    .venv/bin/python tests/benchmarks/bench_filter.py            # full run (a few minutes)
    .venv/bin/python tests/benchmarks/bench_filter.py --quick    # 2 seeds, for a smoke test

Data path, the same for every method: every BVH clip in ../shared/data/mocap that nodes.bag.bvh can
read → exact NiTE-15 positions at 30 Hz (the truth) → the bag importer's sensor model
(nodes.bag.sensor_model.simulate: fitted jitter, bone wobble, 2 % labelled wrong frames) → the
method under test on the positions → retarget (nodes.retarget, MakeHuman rig, method absolute) →
forward kinematics (nodes.rig.forward_kinematics). Errors are against the truth put through the same
retarget (its foot-contact fix off, so that root translation reflects the filter, not the contact
state machine). Evaluation seeds (300, 301, …) differ from the seeds our defaults were tuned on
(outlier gate: 0–9, checked on 100–109 and 200–209; Δ and the rest speeds: 100 and 200) and from
those the baselines' free parameters are tuned on here (1000, 1001).

Real data: CAD-60 0512172825 (standing still) and 0512164529 (brushing teeth); no truth, so
jitter (mean ‖second difference‖), the fraction of frames flagged and the lag against raw.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from scipy.spatial.transform import Rotation  # noqa: E402

from messages.types import FLAG_OUTLIER, FLAG_PREDICTED  # noqa: E402
from nodes.bag.datasets import read_cad60  # noqa: E402
from nodes.bag.importers import downsample_step  # noqa: E402
from nodes.bag.sensor_model import KINDS, simulate  # noqa: E402
from nodes.bag.bvh import bvh_positions_nite15, read_bvh  # noqa: E402
from nodes.filter import (PoseFilter, PoseFilterConfig, SkeletonFilter, SkeletonFilterConfig,  # noqa: E402
                          smooth_offline)
from nodes.rig.forward_kinematics import global_rotations_positions  # noqa: E402
from nodes.retarget import Retargeter  # noqa: E402
from nodes.rig import load_rig  # noqa: E402
from tests.benchmarks.variance_window import variance_window_outliers  # noqa: E402
from tests.benchmarks.filter_baselines import HOLT_PRESETS, KinectHoltFilter, OneEuroPositions  # noqa: E402

DATA = (REPO / ".." / "shared" / "data").resolve()
RATE = 30.0
LAGS = (0, 2, 4, 8)
CAD60_STILL, CAD60_ACTIVE = "0512172825", "0512164529"


# --------------------------------------------------------------------------- methods on positions
def run_ours(x, conf, stamps, lag, **cfg):
    f = SkeletonFilter(SkeletonFilterConfig(lag=lag, **cfg))
    T = len(x)
    y, c = np.array(x, dtype=float), np.array(conf, dtype=float)
    flagged = np.zeros(T, dtype=bool)
    outs = [o for o in (f.step(x[t], conf[t], tag=t) for t in range(T)) if o is not None] + f.flush()
    for o in outs:
        y[o.tag] = o.positions
        predicted = (o.joint_flags & FLAG_PREDICTED).astype(bool)
        c[o.tag] = np.where(predicted, 1.0, conf[o.tag])   # the retarget may trust our predictions
        flagged[o.tag] = bool(o.flags & FLAG_OUTLIER)
    return y, c, flagged, lag


def run_holt(x, conf, stamps, preset):
    f = KinectHoltFilter(HOLT_PRESETS[preset])
    return np.array([f.step(x[t], conf[t]) for t in range(len(x))]), conf, None, 0


def run_one_euro(x, conf, stamps, mincutoff=1.0, beta=0.0, dcutoff=1.0):
    f = OneEuroPositions(15, RATE, mincutoff, beta, dcutoff)
    return np.array([f.step(x[t], stamps[t]) for t in range(len(x))]), conf, None, 0


def run_paper_offline(x, conf, stamps, sigma, window=5, delta=10.0):
    """Paper §2.3 over the whole take: windows of high variance are outliers, then eq. 3 with
    those frames given no weight (their values interpolated by the second-difference prior)."""
    out = variance_window_outliers(x, window, sigma)
    y = smooth_offline(x, delta, (~out).astype(float))
    return y, np.ones_like(conf), out, None


def run_raw(x, conf, stamps):
    return np.asarray(x, dtype=float), conf, None, 0


# --------------------------------------------------------------------------- metrics
def position_error(y, truth):
    return np.linalg.norm(y - truth, axis=-1)


def second_difference(y):
    return np.linalg.norm(np.diff(y, 2, axis=0), axis=-1)


def effective_lag(y, reference, max_shift=10.0, step=0.25):
    """Shift s (frames) minimising mean ‖y(t) − reference(t − s)‖ (linear interpolation)."""
    T = len(y)
    t = np.arange(T, dtype=float)
    best = (np.inf, 0.0)
    flat = reference.reshape(T, -1)
    for s in np.arange(-2.0, max_shift + step, step):
        src = t - s
        ok = (src >= 0) & (src <= T - 1)
        if ok.sum() < T // 2:
            continue
        i0 = np.floor(src[ok]).astype(int)
        i1 = np.minimum(i0 + 1, T - 1)
        a = (src[ok] - i0)[:, None]
        ref = (1 - a) * flat[i0] + a * flat[i1]
        e = np.mean(np.linalg.norm((y.reshape(T, -1)[ok] - ref).reshape(ok.sum(), -1, 3), axis=-1))
        if e < best[0]:
            best = (e, s)
    return best[1]


def retarget_all(rig, x, conf):
    rt = Retargeter(rig, contact_fix=False)
    rots, roots = [], []
    for t in range(len(x)):
        r = rt.step(x[t], conf[t], t / RATE)
        rots.append(r.rotations)
        roots.append(r.root_translation)
    return np.array(rots, dtype=float), np.array(roots, dtype=float)


def run_pose_filter(rots, roots, lag):
    pf = PoseFilter(rots.shape[1], PoseFilterConfig(lag=lag))
    outs = [o for o in (pf.step(rots[t], roots[t], tag=t) for t in range(len(rots))) if o is not None] + pf.flush()
    fr, ft = rots.copy(), roots.copy()
    for o in outs:
        fr[o.tag], ft[o.tag] = o.rotations, o.root_translation
    return fr, ft


def character_pipelines(rig, methods):
    """Every way to get the character's pose from sensor positions: (x, conf, stamps) → (rots, roots)."""
    def after(run):
        def pipeline(x, c, s):
            y, cy, _, _ = run(x, c, s)
            return retarget_all(rig, y, cy)
        return pipeline

    def pose_only(lag):
        return lambda x, c, s: run_pose_filter(*retarget_all(rig, x, c), lag)

    def two_stage(lag):
        def pipeline(x, c, s):
            y, cy, _, _ = run_ours(x, c, s, 0, smooth=False)
            return run_pose_filter(*retarget_all(rig, y, cy), lag)
        return pipeline

    out = {name: after(run) for name, run in methods.items()}
    out["ours /pose only (raw → retarget → smooth), lag 4"] = pose_only(4)
    for L in (2, 4):
        out[f"ours two-stage (/skeleton outliers → retarget → /pose smooth), lag {L}"] = two_stage(L)
    return out


def fk(rig, rots, roots):
    return global_rotations_positions(rig.parents, rig.rest_positions, rots, roots)[1]


def angle(q1, q2):
    a = Rotation.from_quat(q1.reshape(-1, 4), scalar_first=True)
    b = Rotation.from_quat(q2.reshape(-1, 4), scalar_first=True)
    return np.degrees((a.inv() * b).magnitude()).reshape(q1.shape[:-1])


# --------------------------------------------------------------------------- data
def load_clips():
    clips, skipped = {}, {}
    for p in sorted((DATA / "mocap").glob("*/*.bvh")):
        try:
            clip = read_bvh(p)
            truth = bvh_positions_nite15(clip)[::downsample_step(clip.frame_time, RATE)]
        except Exception as e:  # noqa: BLE001 — reported in the table
            text = str(e)
            skipped[f"{p.parent.name}/{p.name}"] = text if len(text) < 160 else text[:157] + "…"
            continue
        clips[f"{p.parent.name}/{p.stem}"] = truth
    return clips, skipped


def tune_baselines(clips, seeds):
    """One Euro (min cutoff, β), the paper's σ (best F1) and Δ (least error), on the tuning seeds."""
    takes = [(truth, simulate(truth, RATE, s)) for truth in clips.values() for s in seeds]
    best_oe = (np.inf, None)
    for mincutoff in (0.5, 1.0, 2.0, 4.0, 8.0):
        for beta in (0.0, 0.5, 2.0, 8.0, 32.0):
            errs = []
            for truth, take in takes:
                stamps = np.arange(len(truth)) / RATE
                y = run_one_euro(take.positions, take.confidence, stamps, mincutoff, beta)[0]
                errs.append(position_error(y, truth).mean())
            e = float(np.mean(errs))
            if e < best_oe[0]:
                best_oe = (e, (mincutoff, beta))
    best_sigma = (-1.0, None)
    for sigma in (1e-4, 3e-4, 1e-3, 3e-3, 1e-2, 3e-2, 1e-1):
        tp = fp = fn = 0
        for truth, take in takes:
            out = variance_window_outliers(take.positions, 5, sigma)
            tp += int((out & take.wrong).sum())
            fp += int((out & ~take.wrong).sum())
            fn += int((~out & take.wrong).sum())
        f1 = 2 * tp / max(2 * tp + fp + fn, 1)
        if f1 > best_sigma[0]:
            best_sigma = (f1, sigma)
    best_delta = (np.inf, None)
    for delta in (1.0, 2.0, 5.0, 10.0, 30.0, 100.0):
        e = np.mean([position_error(run_paper_offline(take.positions, take.confidence, None, best_sigma[1],
                                                      delta=delta)[0], truth).mean() for truth, take in takes])
        if e < best_delta[0]:
            best_delta = (e, delta)
    return best_oe[1], best_sigma[1], best_delta[1]


# --------------------------------------------------------------------------- report helpers
def pct(a, q):
    return float(np.percentile(a, q)) if len(a) else float("nan")


def machine():
    cpu = platform.processor() or platform.machine()
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return f"{cpu}, {os.cpu_count()} cores, load {load:.1f} (shared with other jobs: numbers are noisy)"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=10, help="evaluation seeds for outliers and position error")
    ap.add_argument("--retarget-seeds", type=int, default=3, help="seeds put through retarget + FK")
    ap.add_argument("--quick", action="store_true", help="2 seeds, 1 retarget seed")
    args = ap.parse_args()
    if args.quick:
        args.seeds, args.retarget_seeds = 2, 1
    if not DATA.is_dir():
        print(f"real datasets not found at {DATA}")
        return 1
    t_start = time.time()
    print(f"# Filter benchmark — {machine()}\n")
    clips, skipped = load_clips()
    print(f"clips: {', '.join(f'{k} ({len(v)} frames)' for k, v in clips.items())}")
    for k, why in skipped.items():
        print(f"skipped {k}: {why}")
    (oe_min, oe_beta), sigma, paper_delta = tune_baselines(clips, (1000, 1001))
    print(f"tuned on seeds 1000-1001: One Euro min cutoff {oe_min} Hz, β {oe_beta}; "
          f"paper: variance σ {sigma} m² over 5-frame windows, Δ {paper_delta}\n")
    rig = load_rig(REPO / "rigs" / "makehuman" / "rig.yaml")

    methods = {
        "raw": lambda x, c, s: run_raw(x, c, s),
        "Holt default": lambda x, c, s: run_holt(x, c, s, "default"),
        "Holt v2": lambda x, c, s: run_holt(x, c, s, "v2"),
        "One Euro default": lambda x, c, s: run_one_euro(x, c, s),
        f"One Euro tuned ({oe_min}, {oe_beta})": lambda x, c, s: run_one_euro(x, c, s, oe_min, oe_beta),
        "paper offline (whole take)": lambda x, c, s: run_paper_offline(x, c, s, sigma, delta=paper_delta),
        **{f"ours lag {L}": (lambda L: lambda x, c, s: run_ours(x, c, s, L))(L) for L in LAGS},
    }
    seeds = list(range(300, 300 + args.seeds))
    pipelines = character_pipelines(rig, methods)
    structural = {name: (None if name.startswith("paper") else int(name.rsplit(" ", 1)[-1]) if "lag" in name else 0)
                  for name in pipelines}
    det = {name: Counter() for name in ("ours lag 4", "paper offline (whole take)")}
    missed_at_start = 0
    pos_err = defaultdict(list)
    rot_err = defaultdict(list)
    fk_err = defaultdict(list)
    fk_local_err = defaultdict(list)
    lag_eff = defaultdict(list)
    for name, truth in clips.items():
        truth_rots, truth_roots = retarget_all(rig, truth, np.ones(truth.shape[:2]))
        truth_fk = fk(rig, truth_rots, truth_roots)
        truth_local = truth_fk - truth_fk[:, :1]
        driven = angle(truth_rots, np.tile([1.0, 0, 0, 0], truth_rots.shape[:-1] + (1,))).max(axis=0) > 1.0
        stamps = np.arange(len(truth)) / RATE
        for seed in seeds:
            take = simulate(truth, RATE, seed)
            x, conf = take.positions.astype(float), take.confidence.astype(float)
            for mname, run in methods.items():
                y, c, flagged, lag = run(x, conf, stamps)
                pos_err[mname].append(position_error(y, truth).ravel())
                if mname in det and flagged is not None:
                    d = det[mname]
                    for t, k in enumerate(take.kinds):
                        d[(k, flagged[t])] += 1
                    if mname == "ours lag 4":
                        missed_at_start += int((take.wrong[:3] & ~flagged[:3]).sum())
            if seed >= seeds[0] + args.retarget_seeds:
                continue
            for pname, pipeline in pipelines.items():
                rots, roots = pipeline(x, conf, stamps)
                rot_err[pname].append(angle(rots, truth_rots)[:, driven].ravel())
                pos = fk(rig, rots, roots)
                local = pos - pos[:, :1]
                fk_err[pname].append(position_error(pos, truth_fk).ravel())
                fk_local_err[pname].append(position_error(local, truth_local).ravel())
                if structural[pname] is not None and len(truth) > 60:
                    lag_eff[pname].append(structural[pname] + effective_lag(local, truth_local))

    # ------------------------------------------------------------------ table 1: outliers
    print(f"## Outlier detection — {len(clips)} mocap clips × {len(seeds)} seeds (sensor model, 2 % wrong frames)\n")
    print("| detector | kind | wrong frames | recall | precision: TP / (TP + all false alarms) |")
    print("|---|---|---:|---:|---:|")
    for dname, d in det.items():
        fp = d[("ok", True)]
        n_ok = fp + d[("ok", False)]
        tp_all = sum(d[(k, True)] for k in KINDS)
        n_all = tp_all + sum(d[(k, False)] for k in KINDS)
        for k in KINDS:
            tp, n = d[(k, True)], d[(k, True)] + d[(k, False)]
            print(f"| {dname} | {k} | {n} | {tp / max(n, 1):.3f} | {tp / max(tp + fp, 1):.3f} |")
        print(f"| {dname} | **all** | {n_all} | **{tp_all / max(n_all, 1):.3f}** | "
              f"**{tp_all / max(tp_all + fp, 1):.3f}** ({fp} false alarms in {n_ok} good frames) |")
    print(f"\nours: {missed_at_start} of the missed wrong frames are in the first 3 frames of a take "
          "(nothing before them to compare with).\n")

    # ------------------------------------------------------------------ table 2: errors
    print(f"## Error vs truth — rotations and FK positions on {args.retarget_seeds} seed(s), "
          f"sensor-joint positions on {len(seeds)}\n")
    print("| method | rotation error mean / p95 (°) | FK joint error, root-relative, mean / p95 (mm) | "
          "FK joint error with root translation (mm) | sensor joint error mean / p95 (mm) | "
          "lag: structural + effective, on the character (frames) | ms at 30 Hz |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for mname in pipelines:
        r = np.concatenate(rot_err[mname]) if rot_err[mname] else np.array([])
        f = np.concatenate(fk_err[mname]) * 1e3 if fk_err[mname] else np.array([])
        fl = np.concatenate(fk_local_err[mname]) * 1e3 if fk_local_err[mname] else np.array([])
        p = np.concatenate(pos_err[mname]) * 1e3 if pos_err[mname] else np.array([])
        lag = float(np.median(lag_eff[mname])) if lag_eff[mname] else float("nan")
        lag_text = "offline" if mname.startswith("paper") else f"{lag:.2f}"
        ms_text = "—" if mname.startswith("paper") else f"{lag * 1000 / RATE:.0f}"
        p_text = f"{p.mean():.1f} / {pct(p, 95):.1f}" if len(p) else "—"
        print(f"| {mname} | {r.mean():.2f} / {pct(r, 95):.2f} | {fl.mean():.1f} / {pct(fl, 95):.1f} "
              f"| {f.mean():.0f} / {pct(f, 95):.0f} | {p_text} | {lag_text} | {ms_text} |")

    # ------------------------------------------------------------------ table 3: real CAD-60
    print("\n## Real Kinect data (CAD-60, no truth)\n")
    print("Jitter = mean ‖second difference‖ per joint and frame: of the 15 sensor joints as filtered, and of "
          "the character's 19 joints after retarget + FK (root-relative). Lag against raw, on the character.\n")
    print("| take | method | sensor-joint jitter mean / p95 (mm) | character jitter mean / p95 (mm) | "
          "frames flagged | lag vs raw (frames) |")
    print("|---|---|---:|---:|---:|---:|")
    for tid, label in ((CAD60_STILL, "still"), (CAD60_ACTIVE, "brushing teeth")):
        take = read_cad60(DATA / "kinect" / "CAD60" / f"{tid}.txt")
        x, conf = take.positions.astype(float), take.confidence.astype(float)
        stamps = take.stamps - take.stamps[0]
        raw_rots, raw_roots = retarget_all(rig, x, conf)
        raw_pos = fk(rig, raw_rots, raw_roots)
        raw_local = raw_pos - raw_pos[:, :1]
        for pname, pipeline in pipelines.items():
            sensor_text, fl = "—", "—"
            if pname in methods:
                y, _, flagged, _ = methods[pname](x, conf, stamps)
                j = second_difference(y).ravel() * 1e3
                sensor_text = f"{j.mean():.2f} / {pct(j, 95):.2f}"
                fl = f"{flagged.mean() * 100:.1f} %" if flagged is not None else "—"
            elif "two-stage" in pname:
                flagged = run_ours(x, conf, stamps, 0, smooth=False)[2]
                fl = f"{flagged.mean() * 100:.1f} %"
            rots, roots = pipeline(x, conf, stamps)
            pos = fk(rig, rots, roots)
            local = pos - pos[:, :1]
            jc = second_difference(local).ravel() * 1e3
            lag_text = ("offline" if structural[pname] is None
                        else f"{structural[pname] + effective_lag(local, raw_local):.2f}")
            print(f"| {tid} {label} | {pname} | {sensor_text} | {jc.mean():.2f} / {pct(jc, 95):.2f} | {fl} "
                  f"| {lag_text} |")

    # ------------------------------------------------------------------ table 4: compute
    longest = max(clips, key=lambda k: len(clips[k]))
    print(f"\n## Compute per frame (µs) over {longest} ({len(clips[longest])} frames), 7 runs: CPU time per "
          "frame and median wall time of one frame, each as median (min – max) over the runs\n")
    take = simulate(clips[longest], RATE, 7)
    rots, roots = retarget_all(rig, take.positions.astype(float), take.confidence.astype(float))
    rows = {
        "ours /skeleton (15 joints), lag 4": lambda: _time_skeleton(take),
        f"ours /pose ({rig.n_joints} joints + root), lag 4": lambda: _time_pose(rots, roots, rig.n_joints),
        "Holt default (15 joints)": lambda: _time_call(KinectHoltFilter(HOLT_PRESETS["default"]).step,
                                                       take.positions, take.confidence),
        "One Euro reference package (45 scalar filters)": lambda: _time_call(
            OneEuroPositions(15, RATE).step, take.positions, np.arange(len(take.positions)) / RATE),
    }
    print("| filter | CPU per frame | wall, median frame |")
    print("|---|---:|---:|")
    for label, fn in rows.items():
        cpu, wall = np.array([fn() for _ in range(7)]).T
        print(f"| {label} | {np.median(cpu):.1f} ({cpu.min():.1f} – {cpu.max():.1f}) "
              f"| {np.median(wall):.1f} ({wall.min():.1f} – {wall.max():.1f}) |")
    print(f"\n(benchmark wall time {time.time() - t_start:.0f} s)")
    return 0


def _per_frame(step_frame, n):
    """(CPU µs per frame, median wall µs of single frames): CPU time leaves out the time this
    process waited for a core on the shared machine; the median single frame is robust to it too."""
    wall = np.empty(n)
    cpu0 = time.thread_time()
    for t in range(n):
        t0 = time.perf_counter()
        step_frame(t)
        wall[t] = time.perf_counter() - t0
    return (time.thread_time() - cpu0) / n * 1e6, float(np.median(wall)) * 1e6


def _time_skeleton(take):
    f = SkeletonFilter(SkeletonFilterConfig(lag=4))
    x, c = take.positions.astype(float), take.confidence.astype(float)
    return _per_frame(lambda t: f.step(x[t], c[t], tag=t), len(x))


def _time_pose(rots, roots, n):
    f = PoseFilter(n, PoseFilterConfig(lag=4))
    return _per_frame(lambda t: f.step(rots[t], roots[t], tag=t), len(rots))


def _time_call(step, xs, second):
    return _per_frame(lambda t: step(xs[t], second[t]), len(xs))


if __name__ == "__main__":
    sys.exit(main())

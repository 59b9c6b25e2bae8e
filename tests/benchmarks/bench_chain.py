"""Whole-chain fidelity (issue 12): does the character move like the performer, on every mocap clip?

Run: ``.venv/bin/python tests/benchmarks/bench_chain.py`` (from the repo root; ~4 min on 2 cores;
``--clips 08_09,005_17`` for a subset, ``--seeds 11,12`` for other sensor seeds, ``--kinect`` adds
the real Kinect takes, ``--graph launch/live.yaml`` another graph).

For every BVH clip in ../shared/data/mocap (cmu/ and cmu_ccrig/), at 30 Hz, the truth (NiTE-15
positions) goes through the sensor model with what real trackers do (``sensor_model.REAL_TRACKER``:
camera pitch drawn within ±8° per take, 2 % wrong frames in bursts of 1–3, confidence-0 episodes
whose joints keep moving with more noise, joints hidden by the torso when the performer turns away)
and then through the nodes of the demo graph (``launch/demo.yaml``) — the very classes the nodes
call, built from the graph's parameters by the nodes' own functions: /skeleton filter → retarget →
(the /pose check, when the graph has one). Measured on the character (forward kinematics of the
published Pose) against the performer:

* **frames correct** — each of the 14 NiTE bones on the character within 20° of the performer's,
  after one best-fit rotation per take, and no hand inside the torso or a thigh where the
  performer's is not (``constraints.hands_inside_body`` on both);
* **root drift** — the character's pelvis against the performer's hip centre scaled by the
  leg-length ratio (character leg / performer leg), both in the character frame, minus one
  constant offset per take (the median), mm, split horizontal / vertical;
* **planted-foot slide** — per contact of the performer's foot (within 4 cm of its low and slower
  than 0.2 m/s for ≥ 5 frames), the character foot's largest horizontal excursion, mm;
* **twist** — upper arm and forearm against the BVH's own rotations (``metrics.arm_twist_errors``)
  from the first frame, mean |error| over frames with the elbow bent > 25° (a straight arm's twist
  is invisible to 15 points);
* the cleaned skeleton's own frames correct (the filter output against the truth) for comparison,
  the /pose check's flags, the estimated camera tilt against the simulated one, and the per-frame
  cost of each stage.

The same on clean truth (no sensor model at all). Tune on seed 0; report seeds you did not tune on.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import zlib
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

import numpy as np

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

import messages as msg  # noqa: E402
from messages.joint_sets import J, NITE15_BONES  # noqa: E402
from nodes.bag import sensor_model  # noqa: E402
from nodes.bag.bvh import bvh_global_rotations_camera, bvh_positions_nite15, read_bvh  # noqa: E402
from nodes.bag.importers import downsample_step  # noqa: E402
from nodes.filter.from_params import pose_filter_from_params, skeleton_filter_from_params  # noqa: E402
from nodes.filter.node import FilterNode  # noqa: E402
from nodes.retarget.constraints import hands_inside_body  # noqa: E402
from nodes.retarget.from_params import retargeter_from_params  # noqa: E402
from nodes.retarget.node import RetargetNode  # noqa: E402
from nodes.rig import load_rig  # noqa: E402
from nodes.rig.forward_kinematics import Kinematics, quaternions_to_matrices  # noqa: E402
from nodes.runtime.launch import load_launch  # noqa: E402
from nodes.runtime.params import validate  # noqa: E402
from tests.retarget.metrics import arm_twist_errors, landmark_positions, source_planted  # noqa: E402

DATA = REPO / ".." / "shared" / "data"
RATE = 30.0
BONE_A = np.array([b[0] for b in NITE15_BONES])
BONE_B = np.array([b[1] for b in NITE15_BONES])


# ----------------------------------------------------------------------------- the chain
@dataclass
class Graph:
    clean: SimpleNamespace | None      # /skeleton filter parameters
    retarget: SimpleNamespace
    pose_check: SimpleNamespace | None  # /pose/raw filter parameters
    rig_path: str


def graph_settings(path: Path) -> Graph:
    """The parameters of the /skeleton filter, the retarget and the /pose filter of a launch file."""
    desc = load_launch(path)
    clean = pose = ret = None
    rig = "rigs/makehuman/rig.yaml"
    for spec in desc.nodes:
        if spec.node_type == "filter":
            p = validate(FilterNode.parameters, spec.params, spec.where)
            if p.input == "skeleton":
                clean = p
            else:
                pose = p
        elif spec.node_type == "retarget":
            ret = validate(RetargetNode.parameters, spec.params, spec.where)
            rig = ret.rig
    return Graph(clean, ret, pose, rig)


@dataclass
class ChainOutput:
    local: np.ndarray           # (T, J, 3, 3) published local rotations
    translation: np.ndarray     # (T, 3)
    cleaned: np.ndarray         # (T, 15, 3) the filter's output (sensor frame)
    pose_flags: np.ndarray      # (T,) frame flags of the /pose check (0 without one)
    up_estimate: np.ndarray     # (3,) the retarget's camera up at the end of the take
    cost_ms: dict


def run_chain(graph: Graph, rig, positions: np.ndarray, confidence: np.ndarray,
              stamps: np.ndarray | None = None) -> ChainOutput:
    T = len(positions)
    stamps = np.arange(T) / RATE if stamps is None else stamps
    sk = skeleton_filter_from_params(graph.clean) if graph.clean is not None else None
    rt = retargeter_from_params(graph.retarget, rig)
    pf = pose_filter_from_params(graph.pose_check, rig.n_joints) if graph.pose_check is not None else None
    outs: list = [None] * T
    costs = {"filter": [], "retarget": [], "pose_check": []}
    cleaned = np.full((T, 15, 3), np.nan)

    def to_retarget(o):
        t = o.tag
        cleaned[t] = o.positions
        conf = np.where(o.joint_flags & msg.FLAG_PREDICTED, graph.clean.predicted_confidence, o.confidence)
        t0 = time.perf_counter()
        r = rt.step(o.positions, conf, stamps[t], joint_flags=o.joint_flags)
        costs["retarget"].append(time.perf_counter() - t0)
        if pf is None:
            outs[t] = (r.rotations, r.root_translation, 0)
            return
        t0 = time.perf_counter()
        q = pf.step(r.rotations, r.root_translation, tag=t)
        costs["pose_check"].append(time.perf_counter() - t0)
        if q is not None:
            outs[q.tag] = (q.rotations, q.root_translation, q.flags)

    for t in range(T):
        if sk is None:
            to_retarget(SimpleNamespace(tag=t, positions=positions[t].astype(np.float64),
                                        confidence=confidence[t], joint_flags=np.zeros(15, np.uint8)))
            continue
        t0 = time.perf_counter()
        o = sk.step(positions[t], confidence[t], tag=t)
        costs["filter"].append(time.perf_counter() - t0)
        if o is not None:
            to_retarget(o)
    if sk is not None:
        for o in sk.flush():
            if o.tag is not None:
                to_retarget(o)
    missing = [t for t in range(T) if outs[t] is None]
    if missing:
        raise RuntimeError(f"the chain published no pose for {len(missing)} frames (first {missing[0]})")
    q = np.array([o[0] for o in outs], dtype=np.float64)
    return ChainOutput(quaternions_to_matrices(q), np.array([o[1] for o in outs], dtype=np.float64), cleaned,
                       np.array([o[2] for o in outs]), np.asarray(rt.up_cam, dtype=float).copy(),
                       {k: 1e3 * float(np.median(v)) if v else 0.0 for k, v in costs.items()})


# ----------------------------------------------------------------------------- metrics
def best_rotation(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """R minimising Σ |R src − dst|² over rows (Kabsch, proper rotation)."""
    H = src.T @ dst
    U, _, Vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(Vt.T @ U.T))
    return Vt.T @ np.diag([1.0, 1.0, d]) @ U.T


def with_pelvis(P: np.ndarray) -> np.ndarray:
    return np.concatenate([P, 0.5 * (P[:, [J["L_HIP"]]] + P[:, [J["R_HIP"]]])], axis=1)


def bone_dirs(P: np.ndarray) -> np.ndarray:
    d = P[:, BONE_B] - P[:, BONE_A]
    return d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-9)


def bones_correct(char_pts: np.ndarray, truth: np.ndarray, limit: float = 20.0):
    """(T,) all 14 bones within ``limit``° after one best-fit rotation; (T, 14) errors; R."""
    a, b = bone_dirs(truth), bone_dirs(char_pts[:, :15])
    R = best_rotation(a.reshape(-1, 3), b.reshape(-1, 3))
    err = np.degrees(np.arccos(np.clip(((a @ R.T) * b).sum(-1), -1.0, 1.0)))
    return (err < limit).all(axis=1), err, R


def hands_in_body(pts16: np.ndarray) -> np.ndarray:
    return np.array([hands_inside_body(p) for p in pts16])


def slides(feet_char: np.ndarray, planted: np.ndarray, up: np.ndarray, min_frames: int = 5) -> list:
    H = np.eye(3) - np.outer(up, up)
    out = []
    for k in range(2):
        t, T = 0, len(planted)
        while t < T:
            if planted[t, k]:
                s = t
                while t < T and planted[t, k]:
                    t += 1
                if t - s >= min_frames:
                    seg = (feet_char[s:t, k] - feet_char[s, k]) @ H.T
                    out.append(float(np.linalg.norm(seg, axis=1).max()))
            t += 1
    return out


def measure(rig, clip, truth: np.ndarray, rot_cam: np.ndarray, out: ChainOutput, camera: np.ndarray) -> dict:
    kin = Kinematics(rig.parents, rig.rest_positions)
    G = kin.global_rotations(out.local)
    pos = kin.positions(G, out.translation)
    lm = np.array([landmark_positions(rig, G[t], pos[t]) for t in range(len(G))])
    truth16 = with_pelvis(truth)
    ok_bones, err, R = bones_correct(lm, truth)
    bad_hand = (hands_in_body(lm) & ~hands_in_body(truth16)).any(axis=1)
    ok = ok_bones & ~bad_hand
    # the cleaned skeleton alone (in the sensor frame: undo the camera pitch)
    cl = out.cleaned @ camera
    ok_clean = bones_correct(with_pelvis(cl), truth)[0]
    # root drift: character pelvis vs the performer's hip centre × leg ratio
    leg_truth = np.median(0.5 * (np.linalg.norm(truth[:, J["L_KNEE"]] - truth[:, J["L_HIP"]], axis=1)
                                 + np.linalg.norm(truth[:, J["L_FOOT"]] - truth[:, J["L_KNEE"]], axis=1)
                                 + np.linalg.norm(truth[:, J["R_KNEE"]] - truth[:, J["R_HIP"]], axis=1)
                                 + np.linalg.norm(truth[:, J["R_FOOT"]] - truth[:, J["R_KNEE"]], axis=1)))
    k = 0.5 * (rig.leg_length("L") + rig.leg_length("R")) / leg_truth
    ref = k * truth16[:, 15] @ R.T
    d = lm[:, 15] - ref
    d = d - np.median(d, axis=0)
    up = rig.up
    vert = np.abs(d @ up)
    horiz = np.linalg.norm(d - np.outer(d @ up, up), axis=1)
    # the same with the leg ratio fitted to the take (what a perfect leg-length estimate would give):
    # a Kinect SDK skeleton's bones wobble, so a few seconds of them measure the legs to a few %
    Hp = np.eye(3) - np.outer(up, up)
    a_, b_ = (ref - ref.mean(axis=0)) @ Hp.T, (lm[:, 15] - lm[:, 15].mean(axis=0)) @ Hp.T
    s_fit = float((a_ * b_).sum() / max((a_ * a_).sum(), 1e-12))
    dh = b_ - s_fit * a_
    horiz_fit = np.linalg.norm(dh - np.median(dh, axis=0), axis=1)
    # planted-foot slide, per contact of the performer's foot
    feet = truth[:, [J["L_FOOT"], J["R_FOOT"]]]
    planted = source_planted(feet, 1.0 / RATE)
    sl = slides(lm[:, [J["L_FOOT"], J["R_FOOT"]]], planted, up)
    # twist against the BVH's rotations, from the first frame
    res = [SimpleNamespace(global_rotations=G[t], points=truth16[t] @ R.T) for t in range(len(G))]
    tw = []
    for side in "LR":
        e = arm_twist_errors(rig, res, clip, R, side, rotations_camera=rot_cam)
        bent = e["bend"] > 25.0
        tw.append((np.abs(e["upper"][bent]), np.abs(e["fore"][bent])))
    upper = np.concatenate([t[0] for t in tw])
    fore = np.concatenate([t[1] for t in tw])
    # the camera's up as estimated by the retarget, against the simulated one (deg)
    true_up = camera @ np.array([0.0, 1.0, 0.0])
    tilt_err = float(np.degrees(np.arccos(np.clip(out.up_estimate @ true_up, -1, 1))))
    return dict(frames=len(G), correct=100 * ok.mean(), clean_skel=100 * ok_clean.mean(),
                bad_hand=int(bad_hand.sum()), bones_bad=100 * (~ok_bones).mean(),
                h=1000 * horiz, v=1000 * vert, hfit=1000 * horiz_fit, slide=1000 * np.array(sl), upper=upper, fore=fore,
                pose_flags=100 * float((out.pose_flags & msg.FLAG_OUTLIER != 0).mean()),
                tilt_err=tilt_err, cost=out.cost_ms)


# ----------------------------------------------------------------------------- clips
def clips(names: list[str] | None) -> list[tuple[str, object, np.ndarray, np.ndarray]]:
    paths = sorted((DATA / "mocap" / "cmu").glob("*.bvh")) + sorted((DATA / "mocap" / "cmu_ccrig").glob("*.bvh"))
    out = []
    for p in paths:
        if names and p.stem not in names:
            continue
        c = read_bvh(p)
        step = downsample_step(c.frame_time, RATE)
        out.append((p.stem, c, bvh_positions_nite15(c)[::step], bvh_global_rotations_camera(c)[::step]))
    return out


def fmt(x: np.ndarray) -> str:
    if len(x) == 0:
        return "–"
    return f"{x.mean():.0f} / {np.percentile(x, 95):.0f} / {x.max():.0f}"


def table(rows: list[tuple[str, dict]], title: str) -> None:
    print(f"\n### {title}\n")
    print("| clip | frames | correct % | cleaned skeleton % | hand in body | root horiz mean/p95/max mm |"
          " root horiz p95, leg ratio fitted | root vert mean/p95/max mm | foot slide p95 mm (contacts) | twist upper / fore mean ° |"
          " /pose check flags % | tilt error ° |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name, m in rows:
        sl = m["slide"]
        print(f"| {name} | {m['frames']} | {m['correct']:.1f} | {m['clean_skel']:.1f} | {m['bad_hand']} |"
              f" {fmt(m['h'])} | {np.percentile(m['hfit'], 95):.0f} | {fmt(m['v'])} |"
              f" {np.percentile(sl, 95) if len(sl) else float('nan'):.1f} ({len(sl)}) |"
              f" {m['upper'].mean() if len(m['upper']) else float('nan'):.1f} / "
              f"{m['fore'].mean() if len(m['fore']) else float('nan'):.1f} |"
              f" {m['pose_flags']:.2f} | {m['tilt_err']:.2f} |")
    n = sum(m["frames"] for _, m in rows)
    cat = lambda key: np.concatenate([m[key] for _, m in rows])  # noqa: E731
    sl = cat("slide")
    correct = sum(m["correct"] * m["frames"] for _, m in rows) / n
    clean = sum(m["clean_skel"] * m["frames"] for _, m in rows) / n
    flags = sum(m["pose_flags"] * m["frames"] for _, m in rows) / n
    print(f"| **pooled** | {n} | **{correct:.2f}** | {clean:.2f} | {sum(m['bad_hand'] for _, m in rows)} |"
          f" **{fmt(cat('h'))}** | {np.percentile(cat('hfit'), 95):.0f} | **{fmt(cat('v'))}** | **{np.percentile(sl, 95) if len(sl) else float('nan'):.1f}** ({len(sl)}) |"
          f" **{cat('upper').mean():.1f} / {cat('fore').mean():.1f}** | {flags:.2f} |"
          f" max {max(m['tilt_err'] for _, m in rows):.2f} |")
    cost = {k: np.median([m["cost"][k] for _, m in rows]) for k in rows[0][1]["cost"]}
    print("\nper-frame cost (median over clips of the per-clip median, ms): "
          + ", ".join(f"{k} {v:.3f}" for k, v in cost.items()))


def kinect_table(graph: Graph, rig) -> None:
    from nodes.bag.datasets import read_cad60, read_msr3d, read_utkinect
    from tests.retarget.metrics import flipped_limb_frames
    print("\n### Real Kinect takes through the chain\n")
    print("flips as in bench_retarget_show.py; hand in body = character hand inside its torso/thighs where the"
          " sensor's is not; standing slide = p95 of the character foot's excursion per contact of the sensor's"
          " foot (low, < 0.2 m/s, ≥ 5 frames); tilt = estimated camera pitch (deg, + = looking down).\n")
    print("| take | frames | flips | hand in body | foot slide p95 mm (contacts) | est. tilt ° |")
    print("|---|---|---|---|---|---|")
    files = (sorted((DATA / "kinect" / "CAD60").glob("0*.txt")) + sorted((DATA / "kinect" / "UTKinect").glob("joints_*.txt"))
             + sorted((DATA / "kinect" / "MSRAction3D").glob("a*_skeleton*.txt"))[:6])
    kin = Kinematics(rig.parents, rig.rest_positions)
    for path in files:
        reader = read_cad60 if "CAD60" in str(path) else read_utkinect if "UTK" in str(path) else read_msr3d
        take = reader(path)
        P = take.positions.astype(np.float64)
        conf = take.confidence if take.confidence is not None else np.ones(P.shape[:2])
        out = run_chain(graph, rig, P, conf, take.stamps)
        G = kin.global_rotations(out.local)
        pos = kin.positions(G, out.translation)
        lm = np.array([landmark_positions(rig, G[t], pos[t]) for t in range(len(G))])
        src = with_pelvis(np.nan_to_num(P))
        bad = (hands_in_body(lm) & ~hands_in_body(src)).any(axis=1)
        res = [SimpleNamespace(global_rotations=G[t]) for t in range(len(G))]
        fl = flipped_limb_frames(rig, res, take.stamps)
        up = out.up_estimate
        tilt = float(np.degrees(np.arctan2(-up[2], up[1])))
        feet = P[:, [J["L_FOOT"], J["R_FOOT"]]]
        dt = float(np.median(np.diff(take.stamps))) if len(P) > 1 else 1 / 30
        planted = source_planted(feet, dt)
        sl = np.array(slides(lm[:, [J["L_FOOT"], J["R_FOOT"]]], planted, rig.up)) * 1000
        print(f"| {path.parent.name}/{path.name} | {len(P)} | {fl['flips']} | {int(bad.sum())} |"
              f" {np.percentile(sl, 95) if len(sl) else float('nan'):.1f} ({len(sl)}) | {tilt:+.1f} |")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--graph", default=str(REPO / "launch" / "demo.yaml"))
    ap.add_argument("--clips", default="", help="comma-separated clip names (default: all)")
    ap.add_argument("--seeds", default="0", help="sensor-model seeds (comma-separated)")
    ap.add_argument("--no-clean", action="store_true", help="skip the clean-truth run")
    ap.add_argument("--kinect", action="store_true", help="also run the real Kinect takes")
    args = ap.parse_args()
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at start")
    graph = graph_settings(Path(args.graph))
    rig = load_rig(REPO / graph.rig_path)
    names = [n for n in args.clips.split(",") if n] or None
    data = clips(names)
    print(f"graph {args.graph}: /skeleton filter {'lag %d' % graph.clean.lag if graph.clean else 'none'},"
          f" /pose check {'yes' if graph.pose_check else 'no'}")
    for seed in [int(s) for s in args.seeds.split(",")]:
        rows = []
        for name, clip, truth, rot in data:
            s = 1000 * seed + zlib.crc32(name.encode()) % 1000   # the same take whatever the subset
            pitch = sensor_model.tracker_pitch(s)
            sim = sensor_model.simulate(truth, RATE, s, pitch_deg=pitch, **sensor_model.REAL_TRACKER)
            out = run_chain(graph, rig, sim.positions, sim.confidence)
            rows.append((f"{name} ({pitch:+.1f}°)", measure(rig, clip, truth, rot, out, sim.camera)))
        table(rows, f"Sensor model (REAL_TRACKER, seed {seed}), through {Path(args.graph).name}")
    if not args.no_clean:
        rows = []
        for name, clip, truth, rot in data:
            out = run_chain(graph, rig, truth, np.ones(truth.shape[:2]))
            rows.append((name, measure(rig, clip, truth, rot, out, np.eye(3))))
        table(rows, "Clean truth (no sensor model)")
    if args.kinect:
        kinect_table(graph, rig)
    print(f"\nload average {os.getloadavg()[0]:.2f} at the end")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""The numbers of issue 4's "Show" list, measured on the real data in ../shared/data.

Run: ``.venv/bin/python tests/benchmarks/bench_retarget_show.py`` (from the repo root; ~2 min).
Prints Markdown tables: bone-direction errors on every CMU clip (absolute and paper) with the
paper's twist drift, arm twist against the BVH's own rotations, planted-foot drift for 0.8× /
1.2× legs with and without the contact fix, and flips / hands-in-torso on every CAD-60 and
UTKinect take. Speed: ``bench_retarget.py``.
"""

from __future__ import annotations

import os
import platform
import sys
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from messages.joint_sets import J, NITE15_BONES, NITE15_JOINTS  # noqa: E402
from nodes.bag.bvh import bvh_positions_nite15, read_bvh  # noqa: E402
from nodes.retarget import Retargeter  # noqa: E402
from nodes.retarget.constraints import hands_inside_torso  # noqa: E402
from nodes.rig import load_rig  # noqa: E402
from tests.retarget.metrics import (TORSO_TRIANGLE, arm_twist_errors, bone_direction_errors,  # noqa: E402
                                    flipped_limb_frames, landmark_positions, planted_foot_drift,
                                    scaled_legs, source_planted)

DATA = REPO / ".." / "shared" / "data"
CLIPS = ["08_09", "09_01", "131_01", "131_02", "131_03"]
MATCHABLE = [k for k, b in enumerate(NITE15_BONES) if b not in TORSO_TRIANGLE]


def run(rig, P, stamps, conf=None, **opt):
    rt = Retargeter(rig, **opt)
    return rt, [rt.step(P[t], None if conf is None else conf[t], stamps[t]) for t in range(len(P))]


def bone_name(k):
    a, b = NITE15_BONES[k]
    return f"{NITE15_JOINTS[a]}→{NITE15_JOINTS[b]}"


def cmu_tables(rig):
    print("\n### Bone directions after retarget + FK onto MakeHuman (deg), every CMU clip\n")
    print("12 bones = all NiTE bones but TORSO→L_HIP/R_HIP, the sides of the rigid pelvis triangle whose shape is"
          " the character's own (their constant offset is listed separately).\n")
    print("*absolute* = defaults (joint limits, hand constraint, contact fix with leg IK); *no fix* = the"
          " same without the contact fix (pure rotation transfer); *paper* = eq. 1-2 without constraints or contact fix; its twist drift = angle between its limb-bone rotations and those of `absolute` without constraints (same directions, so it is pure twist).\n")
    print("| clip | frames | absolute mean (12) | absolute p99 (12) | no fix mean / p99 (12) | absolute mean (14) |"
          " pelvis-triangle sides mean | paper mean (12) | paper p99 (12) | paper twist drift max / at end (deg) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    twist_rows = []
    for name in CLIPS:
        clip = read_bvh(DATA / "mocap" / "cmu" / f"{name}.bvh")
        P = bvh_positions_nite15(clip)
        st = np.arange(len(P)) * clip.frame_time
        rt, res = run(rig, P, st)
        src = P @ rt.plan.C.T
        ea = bone_direction_errors(rig, res, src)
        _, nres = run(rig, P, st, contact_fix=False)
        en = bone_direction_errors(rig, nres, src)[:, MATCHABLE]
        bare = dict(hand_constraint=False, joint_limits=False, contact_fix=False)
        _, pres = run(rig, P, st, method="paper", **bare)
        _, ares = run(rig, P, st, **bare)
        ep = bone_direction_errors(rig, pres, src)
        limbs = [d for d in rt.plan.limbs]
        joints = [d["upper"] for d in limbs] + [d["lower"] for d in limbs]
        Ga = np.array([r.global_rotations[joints] for r in ares])
        Gp = np.array([r.global_rotations[joints] for r in pres])
        drift = np.degrees(Rotation.from_matrix((np.swapaxes(Ga, -1, -2) @ Gp).reshape(-1, 3, 3)).magnitude()
                           ).reshape(len(P), len(joints))
        tri = [k for k in range(14) if k not in MATCHABLE]
        print(f"| {name} | {len(P)} | {ea[:, MATCHABLE].mean():.3f} | {np.percentile(ea[:, MATCHABLE], 99):.3f} |"
              f" {en.mean():.3f} / {np.percentile(en, 99):.3f} | {ea.mean():.3f} | {ea[:, tri].mean():.2f} | {ep[:, MATCHABLE].mean():.3f} |"
              f" {np.percentile(ep[:, MATCHABLE], 99):.3f} | {drift.max():.1f} / {drift[-1].max():.1f} |")
        worst = np.argsort(ea[:, MATCHABLE].mean(axis=0))[-1]
        if ea[:, MATCHABLE].mean(axis=0)[worst] > 0.05:
            print(f"|  | | worst of 12: {bone_name(MATCHABLE[worst])} {ea[:, MATCHABLE[worst]].mean():.2f} mean"
                  f" (constraints at work) | | | | | | | |")
        for side in "LR":
            e = arm_twist_errors(rig, res, clip, rt.plan.C, side)
            twist_rows.append((name, side, e))
    print("\n### Arm twist of `absolute` against the BVH's own joint rotations (deg)\n")
    print("Marker: the elbow's hinge axis. *bent* = frames with the elbow bent > 25° (the bend plane is seen);"
          " *pronation* = the hand's twist about the forearm (CMU puts it in the wrist joint), invisible to"
          " 15 positions.\n")
    print("| clip | arm | bent frames | upper arm mean / p95 (all) | upper arm mean (bent) | forearm mean / p95 (all) |"
          " forearm mean (bent) | pronation mean / p95 |")
    print("|---|---|---|---|---|---|---|---|")
    agg = {k: [] for k in ("upper", "fore", "pronation", "upper_b", "fore_b")}
    for name, side, e in twist_rows:
        bent = e["bend"] > 25
        u, f, p = np.abs(e["upper"]), np.abs(e["fore"]), np.abs(e["pronation"])
        agg["upper"].append(u)
        agg["fore"].append(f)
        agg["pronation"].append(p)
        agg["upper_b"].append(u[bent])
        agg["fore_b"].append(f[bent])
        ub = f"{u[bent].mean():.2f}" if bent.any() else "–"
        fb = f"{f[bent].mean():.2f}" if bent.any() else "–"
        print(f"| {name} | {side} | {bent.mean():.0%} | {u.mean():.1f} / {np.percentile(u, 95):.1f} | {ub} |"
              f" {f.mean():.1f} / {np.percentile(f, 95):.1f} | {fb} | {p.mean():.1f} / {np.percentile(p, 95):.1f} |")
    cat = {k: np.concatenate(v) for k, v in agg.items()}
    print(f"| **all** | | | {cat['upper'].mean():.1f} / {np.percentile(cat['upper'], 95):.1f} |"
          f" {cat['upper_b'].mean():.2f} | {cat['fore'].mean():.1f} / {np.percentile(cat['fore'], 95):.1f} |"
          f" {cat['fore_b'].mean():.2f} | {cat['pronation'].mean():.1f} / {np.percentile(cat['pronation'], 95):.1f} |")


def contact_table(rig):
    print("\n### Foot sliding: planted-foot horizontal drift per step (mm)\n")
    print("Steps = intervals where the BVH's own ankle is within 4 cm of its low and slower than 0.2 m/s"
          " (≥ 5 frames); drift = the character foot's largest horizontal distance from where it landed.\n")
    print("| clip | legs | steps | no fix: median / p95 / max | contact fix: median / p95 / max |")
    print("|---|---|---|---|---|")
    for name in ("08_09", "131_01"):
        clip = read_bvh(DATA / "mocap" / "cmu" / f"{name}.bvh")
        P = bvh_positions_nite15(clip)
        st = np.arange(len(P)) * clip.frame_time
        planted = source_planted(P[:, [J["L_FOOT"], J["R_FOOT"]]], clip.frame_time)
        for factor in (0.8, 1.0, 1.2):
            target = scaled_legs(rig, factor)
            cells = []
            for fix in (False, True):
                _, res = run(target, P, st, contact_fix=fix)
                lm = np.array([landmark_positions(target, r.global_rotations, r.positions) for r in res])
                d = 1000 * np.concatenate([planted_foot_drift(lm[:, J[f]], planted[:, k])
                                           for k, f in enumerate(("L_FOOT", "R_FOOT"))])
                cells.append(f"{np.median(d):.1f} / {np.percentile(d, 95):.1f} / {d.max():.1f}")
            print(f"| {name} | ×{factor} | {len(d)} | {cells[0]} | {cells[1]} |")


def kinect_table(rig):
    from nodes.bag.datasets import read_cad60, read_utkinect
    print("\n### Real Kinect data: every CAD-60 and UTKinect take\n")
    print("Flip = a limb bone twisting about its own axis faster than 2700°/s (90° in one 30 Hz frame) while no"
          " limb's direction moves faster than 1350°/s; glitch = some limb direction moving faster than that"
          " (the sensor's joint jumped). Hands inside the torso: elliptic cylinder (0.75 × 0.55 shoulder"
          " half-widths, from a quarter of the way up from the pelvis to the neck); *sensor* = the input,"
          " *character* = after retarget + FK onto MakeHuman, without / with the constraint.\n")
    print("| take | frames | NaN frames | flips | glitches (with fast twist) | hand inside: sensor | character, no constraint |"
          " character, constraint | flagged frames |")
    print("|---|---|---|---|---|---|---|---|---|")
    files = sorted((DATA / "kinect" / "CAD60").glob("0*.txt")) + sorted((DATA / "kinect" / "UTKinect").glob("joints_*.txt"))
    for path in files:
        take = (read_cad60 if "CAD60" in str(path) else read_utkinect)(path)
        P = take.positions.astype(np.float64)
        src = np.concatenate([P, 0.5 * (P[:, [J["L_HIP"]]] + P[:, [J["R_HIP"]]])], axis=1)
        sensor_in = int(np.array([hands_inside_torso(p) for p in src]).any(axis=1).sum())
        counts = []
        for hc in (False, True):
            _, res = run(rig, P, take.stamps, take.confidence, hand_constraint=hc)
            lm = np.array([landmark_positions(rig, r.global_rotations, r.positions) for r in res])
            counts.append(int(np.array([hands_inside_torso(p) for p in lm]).any(axis=1).sum()))
        nan = sum(not np.isfinite(r.rotations).all() for r in res)
        fl = flipped_limb_frames(rig, res, take.stamps)
        flagged = sum(r.flags != 0 for r in res)
        print(f"| {path.parent.name}/{path.name} | {len(P)} | {nan} | {fl['flips']} | {fl['glitches']} ({fl['twist_in_glitches']}) |"
              f" {sensor_in} | {counts[0]} | {counts[1]} | {flagged} |")


def main() -> int:
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}")
    rig = load_rig(REPO / "rigs" / "makehuman" / "rig.yaml")
    cmu_tables(rig)
    contact_table(rig)
    kinect_table(rig)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

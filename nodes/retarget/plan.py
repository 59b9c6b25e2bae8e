"""What a rig needs from each sensor frame, precomputed once per rig (the retarget "plan").

Sensor points are indexed as in ``messages.joint_sets.NITE15_JOINTS`` plus ``PELVIS`` = 15 (the
midpoint of the hips). Every driven rig bone is solved in one of four ways (ALGORITHMS.md §1):

* ``root`` — the pelvis frame: PELVIS→NECK, with the hip line R_HIP→L_HIP for its heading;
* ``chest`` — TORSO→NECK with the shoulder line fixing its twist;
* ``limb`` — upper arm / thigh (bend plane fixes the twist) with its forearm / shin (a hinge about
  the same bend normal);
* ``swing`` — the minimal rotation from the rest direction in the parent's frame (spine, neck,
  clavicles), whose sensor "from" point may sit off the bone's pivot (solved exactly).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from messages.joint_sets import J as NITE
from nodes.rig import Rig
from nodes.errors import UserError

from .rotations import axis_angle, frame, unit

PELVIS = 15
POINT_INDEX = {**NITE, "PELVIS": PELVIS}

#: Limb chains: (upper sensor bone, lower sensor bone, side of the bend).
LIMBS = (
    ("L_SHOULDER", "L_ELBOW", "L_HAND", "arm"), ("R_SHOULDER", "R_ELBOW", "R_HAND", "arm"),
    ("L_HIP", "L_KNEE", "L_FOOT", "leg"), ("R_HIP", "R_KNEE", "R_FOOT", "leg"),
)
#: Straight-limb fallback: below BEND_LOW the bend plane is ignored, above BEND_HIGH it is trusted
#: (|cos| > 0.925 ≈ 22° is where the cross product stops being a reliable axis).
BEND_LOW_DEG, BEND_HIGH_DEG = 8.0, 22.0
#: ... and the middle joint must stand clear of the line through the outer two by more than the
#: sensor's noise (raw Kinect SDK knees and elbows wander by centimetres): trust from 2 to 5 cm.
BEND_OFFSET_LOW_M, BEND_OFFSET_HIGH_M = 0.02, 0.05
#: A limb's twist turns at most this fast (deg/s): real forearm/upper-arm twist stays below it in
#: everyday motion; a bend plane that swings faster is noise, and a flip would be 180° in a frame.
TWIST_RATE_MAX_DEG_S = 540.0
#: Knees only bend backwards: a measured bend plane turned more than 90° from the reference is a
#: hyperextended (or noisy, nearly straight) knee, not a thigh twisted round; hip rotation is
#: limited to ±60° about the thigh. Shoulders are left free (their twist range is ~±90° and the
#: swing reference is not anatomical neutral).
LEG_TWIST_MAX_DEG = 60.0
#: Joint-limit cones (ALGORITHMS.md §1): centre flexion (deg, around the bend normal) and half-angle.
#: The neck gets 60° rather than the 45° quoted there: CMU subject 131 reaches 58° (131_02).
DEFAULT_LIMITS = {"arm": (75.0, 80.0), "leg": (65.0, 70.0), "neck": (0.0, 60.0)}


@dataclass
class Plan:
    rig: Rig
    n_joints: int
    parents: np.ndarray
    C: np.ndarray                          # camera -> character rotation
    order: list                            # (joint, kind, data) in parents-first order
    root: int
    root_F0: np.ndarray                    # rest frame of the root
    chest: int
    chest_F0: np.ndarray
    limbs: list = field(default_factory=list)   # dicts per limb
    swings: list = field(default_factory=list)  # dicts per swing bone
    followers: list = field(default_factory=list)  # (joint, parent) not driven
    limits: list = field(default_factory=list)  # (joint, axis_local (3,), half_angle_rad)
    sensor_of_joint: dict = field(default_factory=dict)  # joint -> sensor point indices it uses
    leg_length: float = 0.0
    pelvis_rest: np.ndarray = None
    ankle_rest_height: float = 0.0
    foot_landmarks: tuple = ()             # ((carrier joint, rest position, named joint), ...) L, R


def camera_to_character(rig: Rig, camera_up=(0.0, 1.0, 0.0)) -> np.ndarray:
    """Rotation C with ``p_char = C @ p_cam``: camera up -> rig up, and the direction towards
    the sensor (camera -z, the way a performer facing it looks) -> the rig's forward. Both frames
    are right-handed (left, up, forward) and C is a proper rotation: nothing is mirrored."""
    up_c, _ = unit(np.asarray(camera_up, dtype=np.float64))
    fwd_c = np.array([0.0, 0.0, -1.0])
    fwd_c = unit(fwd_c - (fwd_c @ up_c) * up_c)[0]
    cam = np.stack([np.cross(up_c, fwd_c), up_c, fwd_c], axis=1)
    char = np.stack([rig.left, rig.up, rig.forward], axis=1)
    return char @ cam.T


def build_plan(rig: Rig, camera_up=(0.0, 1.0, 0.0), limits: bool = True) -> Plan:
    lm = rig.landmarks
    pos = {k: v.position for k, v in lm.items()}
    heads = rig.rest_positions
    names = rig.joint_names
    by_bone = {bone: names.index(j) for j, bone in rig.drive.items()}

    def err(what):
        return UserError(f"{rig.path}: field 'drive': {what}")

    root = rig.root
    # The pelvis frame: primary PELVIS->NECK (long, so robust to the centimetres of noise raw
    # Kinect hips have), the hip line fixing its heading.
    root_F0, _ = frame((pos["NECK"] - pos["PELVIS"])[None], (pos["L_HIP"] - pos["R_HIP"])[None])
    chest = by_bone[("TORSO", "NECK")]
    if np.linalg.norm(pos["TORSO"] - heads[chest]) > 1e-6:
        raise err(f"TORSO must be the head of {names[chest]!r} (the joint driven by [TORSO, NECK])")
    chest_F0, _ = frame((pos["NECK"] - heads[chest])[None],
                        (pos["L_SHOULDER"] - pos["R_SHOULDER"])[None])
    plan = Plan(rig=rig, n_joints=rig.n_joints, parents=rig.parents,
                C=camera_to_character(rig, camera_up), order=[], root=root, root_F0=root_F0[0],
                chest=chest, chest_F0=chest_F0[0])
    plan.sensor_of_joint[root] = (NITE["L_HIP"], NITE["R_HIP"], NITE["TORSO"])
    plan.sensor_of_joint[chest] = (NITE["TORSO"], NITE["NECK"], NITE["L_SHOULDER"], NITE["R_SHOULDER"])

    fwd = rig.forward
    for a, b, c, kind in LIMBS:
        ju, jl = by_bone[(a, b)], by_bone[(b, c)]
        for j, p in ((ju, a), (jl, b)):
            if np.linalg.norm(pos[p] - heads[j]) > 1e-6:
                raise err(f"{p} must be the head of {names[j]!r} (limb bones pivot at their sensor joint)")
        r1, _ = unit(pos[b] - pos[a])
        r2, _ = unit(pos[c] - pos[b])
        rest_bend = np.degrees(np.arccos(np.clip(r1 @ r2, -1, 1)))
        if rest_bend > BEND_HIGH_DEG:
            n0 = unit(np.cross(r1, r2))[0]
        else:   # straight rest limb: elbows flex forward, knees backward
            hint = fwd if kind == "arm" else -fwd
            n0 = unit(np.cross(r1, hint))[0]
        F0u, _ = frame(r1[None], n0[None])
        F0l, _ = frame(r2[None], n0[None])
        ref = chest if kind == "arm" else root
        plan.limbs.append(dict(upper=ju, lower=jl, a=NITE[a], b=NITE[b], c=NITE[c], r1=r1, r2=r2,
                               n0=n0, F0u=F0u[0], F0l=F0l[0], ref=ref, kind=kind,
                               fold=kind == "leg",
                               twist_max=np.radians(LEG_TWIST_MAX_DEG) if kind == "leg" else np.pi))
        plan.sensor_of_joint[ju] = (NITE[a], NITE[b], NITE[c])
        plan.sensor_of_joint[jl] = (NITE[b], NITE[c])
        if limits:
            centre, half = DEFAULT_LIMITS[kind]
            half = rig.limits_deg.get(names[jl], half)
            # In the upper bone's local frame (= rest frame), flexion turns r1 about n0.
            axis = axis_angle(n0[None], np.radians([centre]))[0] @ r1
            plan.limits.append((jl, axis, np.radians(half), r2))

    special = {root, chest} | {d["upper"] for d in plan.limbs} | {d["lower"] for d in plan.limbs}
    for jn, (a, b) in rig.drive.items():
        j = names.index(jn)
        if j in special:
            continue
        r = pos[b] - heads[j]
        o_rest = heads[j] - pos[a]
        plan.swings.append(dict(joint=j, parent=int(rig.parents[j]), a=POINT_INDEX[a], b=POINT_INDEX[b],
                                r=r, r_len=float(np.linalg.norm(r)), r_hat=unit(r)[0], o_rest=o_rest))
        plan.sensor_of_joint[j] = tuple(NITE[p] if p in NITE else PELVIS for p in (a, b))
        if (a, b) == ("NECK", "HEAD") and limits:
            half = rig.limits_deg.get(jn, DEFAULT_LIMITS["neck"][1])
            plan.limits.append((j, unit(r)[0], np.radians(half), unit(r)[0]))
    # Swing bones are solved after their parents: order them parents-first.
    plan.swings.sort(key=lambda d: d["joint"])
    driven = special | {d["joint"] for d in plan.swings}
    plan.followers = [(j, int(rig.parents[j])) for j in range(rig.n_joints) if j not in driven]
    for j, p in plan.followers:        # followers inherit their parent's sensor dependencies
        plan.sensor_of_joint[j] = plan.sensor_of_joint.get(p, ())

    plan.leg_length = 0.5 * (rig.leg_length("L") + rig.leg_length("R"))
    plan.pelvis_rest = pos["PELVIS"].copy()
    up = rig.up
    plan.ankle_rest_height = float(0.5 * (pos["L_FOOT"] + pos["R_FOOT"]) @ up)
    plan.foot_landmarks = tuple((lm[f].joint, lm[f].position, lm[f].named) for f in ("L_FOOT", "R_FOOT"))
    return plan

"""Measurements of a retarget against ground truth, shared by the tests and bench_retarget_show.

Everything here measures the *character* after forward kinematics (``nodes.rig.forward_kinematics``)
against the *source*: BVH joint positions / rotations, or the Kinect input.
"""

from __future__ import annotations

import numpy as np

from messages.joint_sets import J, NITE15_BONES, NITE15_JOINTS
from nodes.bag.bvh import BvhClip, bvh_global_rotations_camera, bvh_local_rotations, performance_start
from nodes.rig import Rig

POINTS = NITE15_JOINTS + ("PELVIS",)
#: Bones whose direction the character can match exactly; the two TORSO->hip bones are the sides
#: of the rigid pelvis triangle, whose shape is the character's own (proportions differ).
TORSO_TRIANGLE = {(J["TORSO"], J["L_HIP"]), (J["TORSO"], J["R_HIP"])}


def landmark_positions(rig: Rig, global_rotations: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """(16, 3) the character's sensor landmarks (NiTE-15 + PELVIS) in the posed rig."""
    out = np.empty((16, 3))
    for k, name in enumerate(POINTS):
        lm = rig.landmarks[name]
        c = lm.joint
        out[k] = positions[c] + global_rotations[c] @ (lm.position - rig.rest_positions[c])
    return out


def angle_deg(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    u = u / np.linalg.norm(u, axis=-1, keepdims=True)
    v = v / np.linalg.norm(v, axis=-1, keepdims=True)
    return np.degrees(np.arccos(np.clip((u * v).sum(-1), -1.0, 1.0)))


def bone_direction_errors(rig: Rig, results, source_char: np.ndarray) -> np.ndarray:
    """(T, 14) angle (deg) between each NiTE bone on the character and in the source."""
    tgt = np.array([landmark_positions(rig, r.global_rotations, r.positions) for r in results])
    a = np.array([b[0] for b in NITE15_BONES])
    b = np.array([b[1] for b in NITE15_BONES])
    return angle_deg(tgt[:, b] - tgt[:, a], source_char[:, b] - source_char[:, a])


def signed_angle_about(axis: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Signed angle (deg) from u to v about ``axis`` after projecting both onto its normal plane."""
    axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    u = u - (u * axis).sum(-1, keepdims=True) * axis
    v = v - (v * axis).sum(-1, keepdims=True) * axis
    return np.degrees(np.arctan2((np.cross(u, v) * axis).sum(-1), (u * v).sum(-1)))


def _bvh_names(clip: BvhClip, side: str) -> tuple[str, str, str]:
    from nodes.bag.bvh import _RIG_STYLES, rig_style
    names = _RIG_STYLES[rig_style(clip.joint_names)]
    return names[f"{side}_SHOULDER"], names[f"{side}_ELBOW"], names[f"{side}_HAND"]


def bvh_elbow_axis(clip: BvhClip, side: str) -> np.ndarray:
    """The BVH elbow's hinge axis in the upper arm's local frame: the mean axis of the elbow's
    local rotations over the clip (sign: positive flexion)."""
    from scipy.spatial.transform import Rotation
    _, elbow, _ = _bvh_names(clip, side)
    local = bvh_local_rotations(clip)[performance_start(clip):, clip.index(elbow)]
    rv = Rotation.from_matrix(local).as_rotvec()
    big = np.linalg.norm(rv, axis=1) > np.radians(20)
    rv = rv[big] if big.sum() > 10 else rv
    ref = rv[np.argmax(np.linalg.norm(rv, axis=1))]
    rv = np.where((rv @ ref)[:, None] < 0, -rv, rv)
    axis = rv.mean(axis=0)
    axis /= np.linalg.norm(axis)
    # Flexion is positive when it turns the upper arm's direction towards the forearm's.
    upper_dir = clip.offsets[clip.index(elbow)]
    fore_dir = clip.offsets[clip.index(_bvh_names(clip, side)[2])]
    turned = Rotation.from_rotvec(axis * np.radians(60)).apply(fore_dir)
    sign = np.sign(np.cross(upper_dir, turned) @ axis) or 1.0
    return axis * sign


def arm_twist_errors(rig: Rig, results, clip: BvhClip, C: np.ndarray, side: str,
                     rotations_camera: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Signed twist error (deg, per frame) of the character's upper arm and forearm against the
    BVH's own rotations. The twist marker is the elbow's hinge axis: the BVH's (fitted from its
    elbow rotations) carried by its upper-arm / forearm rotations, against the rig's rest bend
    normal carried by the retargeted rotations. CMU skeletons put forearm pronation into the
    wrist joint: ``pronation`` measures the hand's twist about the forearm, which 15 joint
    positions cannot see. ``rotations_camera``: the BVH's camera-frame rotations for the frames of
    ``results`` (default: every frame of the clip)."""
    upper, fore, hand = _bvh_names(clip, side)
    rot = np.einsum("ij,tkjl->tkil", C, bvh_global_rotations_camera(clip) if rotations_camera is None
                    else rotations_camera)
    axis = bvh_elbow_axis(clip, side)
    fore_rest = clip.offsets[clip.index(_bvh_names(clip, side)[2])]
    fore_rest = fore_rest / np.linalg.norm(fore_rest)
    axis_fore = axis - (axis @ fore_rest) * fore_rest
    src_u = rot[:, clip.index(upper)] @ axis
    src_f = rot[:, clip.index(fore)] @ axis_fore
    src_h = rot[:, clip.index(hand)] @ axis_fore          # includes the wrist's pronation
    limb = next(d for d in _plan(rig).limbs if d["a"] == J[f"{side}_SHOULDER"])
    n0 = limb["n0"]
    n0_fore = n0 - (n0 @ limb["r2"]) * limb["r2"]
    G = np.array([r.global_rotations for r in results])
    tgt_u = G[:, limb["upper"]] @ n0
    tgt_f = G[:, limb["lower"]] @ n0_fore
    pts = np.array([r.points for r in results])
    d_upper = pts[:, J[f"{side}_ELBOW"]] - pts[:, J[f"{side}_SHOULDER"]]
    d_fore = pts[:, J[f"{side}_HAND"]] - pts[:, J[f"{side}_ELBOW"]]
    bend = angle_deg(d_upper, d_fore)
    return {"upper": signed_angle_about(d_upper, src_u, tgt_u),
            "fore": signed_angle_about(d_fore, src_f, tgt_f),
            "pronation": signed_angle_about(d_fore, src_h, tgt_f), "bend": bend}


def _plan(rig: Rig):
    from nodes.retarget.plan import build_plan
    return build_plan(rig)


def rotation_jumps(results, joints, bone_dirs_rest: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per frame transition and bone: (twist, swing) in degrees of the frame-to-frame change of
    each bone's global rotation — twist about the bone's own axis, swing of its direction."""
    from scipy.spatial.transform import Rotation
    G = np.array([r.global_rotations for r in results])[:, joints]        # (T, K, 3, 3)
    rel = G[1:] @ np.swapaxes(G[:-1], -1, -2)                               # frame-to-frame
    q = Rotation.from_matrix(rel.reshape(-1, 3, 3)).as_quat(scalar_first=True).reshape(rel.shape[:-2] + (4,))
    axis = np.einsum("tkij,kj->tki", G[1:], bone_dirs_rest)                 # current bone axes
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    along = (q[..., 1:] * axis).sum(-1)
    twist = np.degrees(2 * np.arctan2(np.abs(along), np.abs(q[..., 0])))
    d_prev = np.einsum("tkij,kj->tki", G[:-1], bone_dirs_rest)
    swing = angle_deg(d_prev, axis)
    return twist, swing


def flipped_limb_frames(rig: Rig, results, stamps: np.ndarray, rate_deg_s: float = 2700.0,
                        glitch_deg_s: float = 1350.0) -> dict[str, int]:
    """Counts over frame transitions:

    * ``flips`` — a *flipped limb*: some limb bone twists about its own axis faster than
      ``rate_deg_s`` (90° within one 30 Hz frame; no real limb twists that fast, a bend-plane
      flip is 180° in one frame) in a transition without a glitch;
    * ``glitches`` — some limb bone's *direction* moves faster than ``glitch_deg_s`` (45° in one
      30 Hz frame: the sensor's joint jumped, e.g. a knee snapping from straight to folded);
    * ``twist_in_glitches`` — transitions with a glitch where some bone also twists that fast.
    """
    from nodes.retarget.plan import build_plan
    plan = build_plan(rig)
    joints, dirs = [], []
    for d in plan.limbs:
        joints += [d["upper"], d["lower"]]
        dirs += [d["r1"], d["r2"]]
    twist, swing = rotation_jumps(results, joints, np.array(dirs))
    dt = np.maximum(np.diff(np.asarray(stamps, dtype=np.float64)), 1e-6)[:, None]
    fast_twist = twist / dt > rate_deg_s
    glitch = (swing / dt > glitch_deg_s).any(axis=1)
    return {"flips": int((fast_twist.any(axis=1) & ~glitch).sum()), "glitches": int(glitch.sum()),
            "twist_in_glitches": int((fast_twist.any(axis=1) & glitch).sum())}


def planted_foot_drift(feet_char: np.ndarray, planted: np.ndarray, min_frames: int = 5) -> np.ndarray:
    """Horizontal drift (m) of each planted interval: |end - start| of the foot on the floor
    plane, for a foot trajectory (T, 3) in a frame where +y is up and a planted mask (T,)."""
    drifts = []
    t = 0
    T = len(planted)
    while t < T:
        if planted[t]:
            s = t
            while t < T and planted[t]:
                t += 1
            if t - s >= min_frames:
                seg = feet_char[s:t][:, [0, 2]]
                drifts.append(np.linalg.norm(seg - seg[0], axis=1).max())
        t += 1
    return np.array(drifts)


def scaled_legs(rig: Rig, factor: float) -> Rig:
    """A copy of ``rig`` whose legs (every joint below the hips' leg joints) are ``factor`` longer."""
    import dataclasses
    heads, tails = rig.rest_positions.copy(), rig.rest_tails.copy()
    landmarks = dict(rig.landmarks)
    for side in ("L", "R"):
        hip_joint = rig.landmarks[f"{side}_HIP"].named
        hip = rig.rest_positions[hip_joint]
        sub = [j for j in range(rig.n_joints) if _is_descendant(rig.parents, j, hip_joint)]
        heads[sub] = hip + factor * (heads[sub] - hip)
        tails[sub] = hip + factor * (tails[sub] - hip)
        for name in (f"{side}_KNEE", f"{side}_FOOT"):
            lm = landmarks[name]
            landmarks[name] = dataclasses.replace(lm, position=hip + factor * (lm.position - hip))
    return dataclasses.replace(rig, name=f"{rig.name}-legs{factor:g}", rest_positions=heads,
                               rest_tails=tails, landmarks=landmarks)


def _is_descendant(parents, j, ancestor) -> bool:
    while j >= 0:
        if j == ancestor:
            return True
        j = int(parents[j])
    return False


def source_planted(feet: np.ndarray, dt: float, up_axis: int = 1, height: float = 0.04,
                   speed: float = 0.2) -> np.ndarray:
    """(T, 2) planted mask of the source's feet (T, 2, 3): within ``height`` of their 5th
    percentile height over the clip and slower than ``speed`` m/s horizontally."""
    h = feet[..., up_axis] - np.percentile(feet[..., up_axis], 5, axis=0)
    horiz = np.delete(feet, up_axis, axis=-1)
    v = np.zeros(h.shape)
    v[1:] = np.linalg.norm(np.diff(horiz, axis=0), axis=-1) / dt
    return (h < height) & (v < speed)

"""Skeleton embedding: fit the 19-joint humanoid into a bare mesh (no skeleton) in a T- or A-pose.

The first half of Baran & Popović 2007 ("Automatic rigging and animation of 3D characters")
embeds a skeleton by discrete optimisation over the medial surface; for the one skeleton we need
(an upright humanoid in a rest pose with the arms away from the body) a direct medial fit does
the same job in milliseconds and is easy to check:

1. Frame: up is given; the feet give the forward direction (toes lie ahead of the ankles).
2. Legs: the crotch is the lowest point of the mesh on the mid-sagittal plane; below it the two
   legs are separate. Knee and ankle heights follow Winter's segment proportions (knee at
   0.285 H above the floor, ankle at 0.039 H; "Biomechanics and Motor Control of Human
   Movement", Fig. 4.1) *within the measured leg*, and each joint is moved to the centroid of its
   leg's horizontal cross-section (the medial axis of a limb is the centre of its sections).
3. Trunk: going up from the waist, the armpits are where the trunk's section widens for good
   (the arms join it); the shoulder joints sit 3.5 % of the height above, the neck is the
   narrowest section in the 16 % above the shoulders; spine joints are section centroids at
   MakeHuman's fractions of the hips → neck span.
4. Arms: the hand tip is the vertex farthest out to each side above the crotch; the shoulder
   joint is inside the torso's outline at armpit height. Elbow and wrist divide the
   shoulder → fingertip line in Winter's proportions (upper arm 0.186 : forearm 0.146 :
   hand 0.108) and move to the centroid of the arm's cross-section perpendicular to that line.

It checks the assumptions (legs apart below a crotch between 30 % and 60 % of the height, hands
out from the body, an upright figure) and raises :class:`~nodes.errors.UserError` otherwise.
"""

from __future__ import annotations

import numpy as np

from nodes.errors import UserError

__all__ = ["embed_skeleton", "detect_forward"]

ARM = np.array([0.186, 0.146, 0.108])        # Winter: upper arm, forearm, hand (fractions of H)
ARMPIT_TO_SHOULDER = 0.02                    # shoulder joint above the armpit in a T-pose (fraction of H)
ARMPIT_SLOPE = 0.09                          # ... plus this × sin(arm angle below horizontal)


def _band_centroid(V, F, h, lo, hi):
    """Area-weighted centroid of the triangles whose centre height lies in [lo, hi)."""
    c = V[F].mean(1)
    area = 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1)
    m = (c @ h >= lo) & (c @ h < hi)
    return (c[m] * area[m, None]).sum(0) / max(area[m].sum(), 1e-300) if m.any() else None


def detect_forward(V: np.ndarray, up: np.ndarray, ankles: np.ndarray | None = None,
                   F: np.ndarray | None = None, name: str = "mesh") -> np.ndarray:
    """The horizontal axis the character faces: perpendicular to its widest horizontal extent
    (arms out in a T- or A-pose), towards the side the soles reach out to (toes lie ahead of the
    ankles)."""
    up = np.asarray(up, float) / np.linalg.norm(up)
    h = V @ up
    lo, H = h.min(), np.ptp(h)
    axes = [a for a in np.eye(3) if abs(a @ up) < 1e-9]
    if len(axes) == 2:
        wide = max(axes, key=lambda a: np.ptp(V @ a))
        depth = next(a for a in axes if a is not wide)
    else:
        depth = np.cross(up, np.eye(3)[np.argmin(np.abs(np.eye(3) @ up))])
        depth /= np.linalg.norm(depth)
    if F is not None and len(F):
        soles = _band_centroid(V, F, up, lo, lo + 0.04 * H)
        ref = _band_centroid(V, F, up, lo + 0.06 * H, lo + 0.12 * H) if ankles is None else None
    else:
        soles = V[h < lo + 0.04 * H].mean(0)
        band = V[(h > lo + 0.06 * H) & (h < lo + 0.12 * H)]
        ref = band.mean(0) if len(band) else None
    if ankles is not None:
        ref = np.asarray(ankles).reshape(-1, 3).mean(0)
    if soles is None or ref is None:
        raise UserError(f"{name}: cannot tell which way the character faces from its feet; give --forward")
    return depth if (soles - ref) @ depth >= 0 else -depth


def _section_centroid(P: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    return P.mean(0) if len(P) >= 3 else fallback


def embed_skeleton(V: np.ndarray, F: np.ndarray, up=(0.0, 1.0, 0.0), forward=None,
                   name: str = "mesh") -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Joint name → (head, tail) in the mesh's frame and units for the humanoid's 19 joints
    (names and hierarchy of :data:`nodes.rig.bone_map.RIG_PARENT`)."""
    V = np.asarray(V, dtype=np.float64)
    up = np.asarray(up, dtype=np.float64)
    up /= np.linalg.norm(up)
    fwd = detect_forward(V, up, F=np.asarray(F), name=name) if forward is None else np.asarray(forward, float) / np.linalg.norm(forward)
    left = np.cross(up, fwd)
    # mesh in the (left, up, forward) frame: x = left, y = up, z = forward
    R = np.stack([left, up, fwd])
    P = V @ R.T
    y0, H = P[:, 1].min(), np.ptp(P[:, 1])
    if H <= 0:
        raise UserError(f"{name}: the mesh is flat along 'up'")
    ext = np.ptp(P, axis=0)
    if ext[1] < 0.5 * ext[2]:
        raise UserError(f"{name}: expected an upright character (up {np.round(up, 3).tolist()}); "
                        f"it is {ext[1]:.3g} tall and {ext[2]:.3g} deep — give --up")
    rel = lambda f: y0 + f * H      # noqa: E731  height fraction -> y
    trunk = P[(P[:, 1] > rel(0.55)) & (P[:, 1] < rel(0.65))]
    cx = float(np.median(trunk[:, 0])) if len(trunk) else float(np.median(P[:, 0]))

    # crotch: lowest surface point on the mid-sagittal plane, between 30 and 60 % of the height
    import trimesh as _tm
    sag = _tm.intersections.mesh_plane(_tm.Trimesh(P, F, process=False), [1, 0, 0], [cx, 0, 0])
    mid = sag.reshape(-1, 3) if len(sag) else np.zeros((0, 3))
    mid = mid[(mid[:, 1] > rel(0.25)) & (mid[:, 1] < rel(0.65))]
    if len(mid) == 0:
        raise UserError(f"{name}: expected a humanoid in a T- or A-pose: no surface on the body's mid-plane")
    crotch = float(mid[:, 1].min())
    if not rel(0.30) <= crotch <= rel(0.60):
        raise UserError(f"{name}: expected legs apart below a crotch at 30-60 % of the height; found {(crotch - y0) / H:.0%}")

    import trimesh
    tm = trimesh.Trimesh(P, F, process=False)

    def horizontal_slice(y, side=None, width=0.01, xmin=None, xmax=None):
        """Points of the surface's section by the plane at height y (segment midpoints, repeated
        by length so that centroids are length-weighted), plus the vertices in the band."""
        seg = trimesh.intersections.mesh_plane(tm, [0, 1, 0], [0, y, 0])
        if len(seg):
            mids = seg.mean(1)
            lens = np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1)
            reps = np.maximum(1, np.round(8 * lens / (lens.mean() or 1))).astype(int)
            Q = np.repeat(mids, reps, axis=0)
        else:
            Q = np.zeros((0, 3))
        m = np.abs(Q[:, 1] - y) < max(width, 1e-3) * H
        if side is not None:
            m &= (Q[:, 0] - cx) * side > 0
        if xmin is not None:
            m &= np.abs(Q[:, 0] - cx) >= xmin
        if xmax is not None:
            m &= np.abs(Q[:, 0] - cx) <= xmax
        return Q[m]

    def central_cluster(S, gap=0.02):
        """The run of section points around the body axis (x sorted, split at gaps)."""
        if len(S) == 0:
            return S
        o = np.argsort(S[:, 0])
        xs = S[o, 0]
        cuts = np.flatnonzero(np.diff(xs) > gap * H)
        starts = np.r_[0, cuts + 1]
        ends = np.r_[cuts + 1, len(xs)]
        k = int(np.argmin([0 if xs[a] <= cx <= xs[b - 1] else min(abs(xs[a] - cx), abs(xs[b - 1] - cx))
                           for a, b in zip(starts, ends)]))
        return S[o[starts[k]:ends[k]]]

    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    leg_len = crotch - y0
    joints: dict[str, np.ndarray] = {}
    for side, s in (("L", 1.0), ("R", -1.0)):
        below = horizontal_slice(crotch - 0.03 * H, s, xmax=0.14 * H)
        if len(below) < 3:
            raise UserError(f"{name}: expected two legs below the crotch (none on the {side} side)")
        hip_y = crotch + 0.045 * H
        c = below.mean(0)
        joints[f"hip.{side}"] = np.array([c[0], hip_y, c[2]])
        knee_y = y0 + leg_len * (0.285 / 0.47)
        k = _section_centroid(horizontal_slice(knee_y, s, xmax=0.14 * H), c)
        joints[f"knee.{side}"] = np.array([k[0], knee_y, k[2]])
        ankle_y = y0 + 0.045 * H
        a = _section_centroid(horizontal_slice(y0 + 0.07 * H, s, xmax=0.14 * H), k)
        joints[f"ankle.{side}"] = np.array([a[0], ankle_y, a[2]])
        foot = P[(P[:, 1] < y0 + 0.05 * H) & ((P[:, 0] - cx) * s > 0)]
        front = foot[foot[:, 2] >= np.quantile(foot[:, 2], 0.8)] if len(foot) else foot
        toe = front.mean(0) if len(front) else a + np.array([0, 0, 0.1 * H])
        joints[f"toe.{side}"] = np.array([toe[0], y0 + 0.02 * H, toe[2]])

    # armpits: going up from the waist, the first height where the trunk's section suddenly
    # widens and stays wide (the arms join it); the shoulder joint sits just above, the neck is
    # the narrowest section above the shoulders (searching only there keeps hats out of it)
    def trunk_width(y):
        S = central_cluster(horizontal_slice(y, width=0.006))
        return np.ptp(S[:, 0]) if len(S) > 2 else np.inf

    ys = np.linspace(crotch + 0.08 * H, rel(0.95), 70)
    widths = np.array([trunk_width(y) for y in ys])
    waist = float(np.median(widths[: max(3, len(ys) // 6)]))
    wide = widths > 1.6 * waist
    run = np.array([wide[k:k + 4].all() for k in range(len(ys))])
    armpit_y = float(ys[int(np.argmax(run))]) if run.any() else rel(0.72)
    below = ys[ys < armpit_y - 0.01 * H]
    torso_half = 0.5 * trunk_width(below[-1]) if len(below) else 0.12 * H
    if not np.isfinite(torso_half):
        torso_half = 0.12 * H
    tips = {}
    for side, s_ in (("L", 1.0), ("R", -1.0)):
        upper = P[(P[:, 1] > crotch) & ((P[:, 0] - cx) * s_ > torso_half)]
        if len(upper) == 0:
            raise UserError(f"{name}: expected arms held away from the body (T- or A-pose); none on the {side} side")
        tips[side] = upper[int(np.argmax((upper[:, 0] - cx) * s_))]
        reach = (tips[side][0] - cx) * s_
        if reach < 0.2 * H:
            raise UserError(f"{name}: expected a T- or A-pose: the {side} hand reaches only {reach / H:.0%} of the height out")
    # the lower the arms hang (A-pose), the deeper the armpit lies below the shoulder joint
    drop = np.mean([max(armpit_y - t[1], 0.0) / max(abs(t[0] - cx) - torso_half, 1e-9) for t in tips.values()])
    shoulder_y = armpit_y + (ARMPIT_TO_SHOULDER + ARMPIT_SLOPE * np.sin(np.arctan(drop))) * H
    above = (ys > shoulder_y) & (ys < shoulder_y + 0.16 * H)
    neck_y = float(ys[above][int(np.argmin(widths[above]))]) if above.any() else shoulder_y + 0.075 * H
    neck_sec = central_cluster(horizontal_slice(neck_y, width=0.006))
    neck_c = _section_centroid(neck_sec, np.array([cx, neck_y, 0.0]))
    torso_z = _section_centroid(central_cluster(horizontal_slice(shoulder_y, width=0.01)), neck_c)[2]

    for side, s in (("L", 1.0), ("R", -1.0)):
        tip = tips[side]
        fr = np.cumsum(ARM) / ARM.sum()

        def arm_sections(sh):
            axis = tip - sh
            length = np.linalg.norm(axis)
            axis = axis / length
            pts = []
            for f in fr[:2]:
                q = sh + f * length * axis
                seg = trimesh.intersections.mesh_plane(tm, axis, q)
                mids = seg.mean(1) if len(seg) else np.zeros((0, 3))
                near = mids[np.linalg.norm(mids - q, axis=1) < 0.08 * H]
                pts.append(_section_centroid(near, q))
            return pts, axis, length

        sh = np.array([cx + s * max(torso_half - 0.025 * H, 0.05 * H), shoulder_y, torso_z])
        (el, wr), _, _ = arm_sections(sh)
        # the shoulder lies on the arm's medial axis (the line through the elbow and wrist
        # sections), at the shoulder height: it moves out from inside the torso's outline
        d = el - wr
        if abs(d[1]) > 1e-6 * H and np.sign(d[1]) >= 0:
            x_axis = el[0] + (shoulder_y - el[1]) * d[0] / d[1]
            if 0.05 * H <= (x_axis - cx) * s <= (el[0] - cx) * s:
                sh[0] = x_axis
        pts, axis, length = arm_sections(sh)
        joints[f"shoulder.{side}"] = sh
        joints[f"elbow.{side}"], joints[f"wrist.{side}"] = pts
        joints[f"hand_tip.{side}"] = sh + (fr[1] + 0.6 * (1 - fr[1])) * length * axis
        joints[f"clav.{side}"] = np.array([cx + s * 0.012 * H, shoulder_y - 0.01 * H, torso_z + 0.02 * H])

    hips = 0.5 * (joints["hip.L"] + joints["hip.R"])
    head_head = np.array([cx, neck_y + 0.02 * H, neck_c[2]])
    neck_head = np.array([cx, min(shoulder_y + 0.03 * H, head_head[1] - 0.02 * H), neck_c[2]])
    top = np.array([cx, y0 + H, neck_c[2]])

    def trunk_point(frac):
        y = hips[1] + frac * (neck_head[1] - hips[1])
        S = central_cluster(horizontal_slice(y, width=0.01))
        c = _section_centroid(S, hips)
        return np.array([cx, y, c[2]])

    spine, chest = trunk_point(0.13), trunk_point(0.43)
    out = {"hips": (hips, spine), "spine": (spine, chest), "chest": (chest, neck_head),
           "neck": (neck_head, head_head), "head": (head_head, top)}
    for side in ("L", "R"):
        j = {k.split(".")[0]: v for k, v in joints.items() if k.endswith("." + side)}
        out.update({f"clavicle.{side}": (j["clav"], j["shoulder"]),
                    f"upperarm.{side}": (j["shoulder"], j["elbow"]),
                    f"lowerarm.{side}": (j["elbow"], j["wrist"]),
                    f"hand.{side}": (j["wrist"], j["hand_tip"]),
                    f"upperleg.{side}": (j["hip"], j["knee"]),
                    f"lowerleg.{side}": (j["knee"], j["ankle"]),
                    f"foot.{side}": (j["ankle"], j["toe"])})
    return {k: (h @ R, t @ R) for k, (h, t) in out.items()}

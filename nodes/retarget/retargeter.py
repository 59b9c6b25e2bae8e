"""The retarget pipeline for one performer → one rig, frame by frame (paper §2.1 and its fixes).

Per frame: guard the input (missing / low-confidence joints held or predicted, flagged) → add
PELVIS → turn the points into the character frame → solve global bone rotations (``absolute``
or ``paper``) → local rotations, joint-limit cones → forward kinematics → hands inside the
*character's* torso pushed out and the arms re-solved (the character's proportions decide, not
the performer's) → root translation (performer's pelvis motion scaled by the leg-length ratio, height
above the ankle level of the floor) → foot-contact fix. Output: a Pose's fields.

``Retargeter.step`` is the whole thing; :func:`retarget_sequence` runs it over an array of frames.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

import messages as msg
from messages.joint_sets import J as NITE
from nodes.rig.forward_kinematics import Kinematics, matrices_to_quaternions
from nodes.rig import Rig

from .rotations import min_rotation
from .constraints import (THIGH_RADIUS, TORSO_DEPTH, TORSO_LATERAL, apply_joint_limits, limit_table,
                          push_hands_out_of_body)
from .floor_estimate import FloorEstimator
from .foot_contact import FootContact
from .input_guard import InputGuard
from .plan import PELVIS, build_plan, camera_to_character
from .solve import SolverState, solve_absolute, solve_paper

METHODS = ("absolute", "paper")
_FEET = (NITE["L_FOOT"], NITE["R_FOOT"])
_LEG_FROM = np.array([NITE["L_HIP"], NITE["L_KNEE"], NITE["R_HIP"], NITE["R_KNEE"]])
_LEG_TO = np.array([NITE["L_KNEE"], NITE["L_FOOT"], NITE["R_KNEE"], NITE["R_FOOT"]])
#: Upstream (filter) joint flags passed on; a foot with any of _NOT_MEASURED is never planted.
_UPSTREAM = np.uint8(msg.FLAG_PREDICTED | msg.FLAG_OUTLIER | msg.FLAG_LOW_CONFIDENCE | msg.FLAG_HELD
                     | msg.FLAG_INVALID_INPUT)
LEG_AVERAGE_FRAMES = 300
_NOT_MEASURED = np.uint8(msg.FLAG_PREDICTED | msg.FLAG_HELD | msg.FLAG_INVALID_INPUT)


@dataclass
class RetargetResult:
    rotations: np.ndarray          # (J, 4) float32 local, w x y z
    root_translation: np.ndarray   # (3,) float32
    joint_flags: np.ndarray        # (J,) uint8 FLAG_*
    flags: int
    global_rotations: np.ndarray   # (J, 3, 3) float64
    positions: np.ndarray          # (J, 3) float64 joint heads, character frame (incl. translation)
    points: np.ndarray             # (16, 3) sensor points used, character frame (rotation only)
    contact: np.ndarray            # (2,) bool feet planted
    hands_pushed: np.ndarray       # (2,) bool

    def to_message(self, rig_name: str, stamp: float) -> msg.Pose:
        return msg.Pose(rig=rig_name, rotations=self.rotations, root_translation=self.root_translation,
                        joint_flags=self.joint_flags, flags=int(self.flags), stamp=stamp)


class Retargeter:
    """Stateful per-frame retarget of NiTE-15 joint positions (camera frame, metres) onto a rig."""

    def __init__(self, rig: Rig, method: str = "absolute", *, camera_up=None,
                 contact_fix: bool = True, hand_constraint: bool = True, joint_limits: bool = True,
                 min_confidence: float = 0.5, low_confidence: str = "follow",
                 floor_height: float | None = None, ankle_height: float = 0.08,
                 torso_lateral: float = TORSO_LATERAL, torso_depth: float = TORSO_DEPTH,
                 thigh_radius: float = THIGH_RADIUS):
        """``camera_up``: None estimates the camera's up and the floor from the skeleton over
        time (:mod:`floor_estimate`; :meth:`set_floor` takes a measured one, e.g. from depth);
        a direction fixes it."""
        if method not in METHODS:
            raise ValueError(f"method: expected one of {METHODS}, got {method!r}")
        self.rig, self.method = rig, method
        self.estimate_up = camera_up is None
        up0 = (0.0, 1.0, 0.0) if camera_up is None else camera_up
        self.plan = build_plan(rig, up0, limits=joint_limits)
        self._limits = limit_table(self.plan.limits)
        self._kin = Kinematics(rig.parents, rig.rest_positions)
        self.up_cam = np.asarray(up0, dtype=np.float64) / np.linalg.norm(up0)
        self.floor = FloorEstimator(self.up_cam)
        self.floor_source = "estimate" if self.estimate_up else "parameter"
        self.contact_fix, self.hand_constraint = contact_fix, hand_constraint
        self.floor_height, self.ankle_height = floor_height, ankle_height
        self.torso = (torso_lateral, torso_depth)
        self.thigh_radius = thigh_radius
        self.guard = InputGuard(15, min_confidence, low_confidence)
        self.state = SolverState(self.plan)
        self.contact = FootContact()
        up = rig.up
        self.horizontal = np.eye(3) - np.outer(up, up)
        self.pelvis_rest_h = self.horizontal @ self.plan.pelvis_rest
        self.pelvis_offset_rest = self.plan.pelvis_rest - rig.rest_positions[self.plan.root]
        parents = rig.parents
        self._parents_safe = np.where(parents < 0, 0, parents)
        self._is_root = parents < 0
        J = rig.n_joints
        self._deps = np.zeros((J, 16), dtype=bool)
        for j, pts in self.plan.sensor_of_joint.items():
            self._deps[j, list(pts)] = True
        self._feet_joints = [f[2] for f in self.plan.foot_landmarks]
        self._foot_carrier = np.array([f[0] for f in self.plan.foot_landmarks])
        self._foot_offset = np.array([f[1] for f in self.plan.foot_landmarks]) - rig.rest_positions[self._foot_carrier]
        self._subtree = {j: [k for k in range(J) if self._descends(k, j)] for j, *_ in self.plan.limits}
        # Legs in foot-landmark order (L, R): the limb whose lower bone carries that foot.
        self._legs = [next(d for d in self.plan.limbs if d["lower"] == f[0]) for f in self.plan.foot_landmarks]
        self._leg_subtree = [[k for k in range(J) if self._descends(k, d["lower"])] for d in self._legs]
        names = msg.joint_sets.NITE15_JOINTS + ("PELVIS",)
        self._lm_carrier = np.array([rig.landmarks[n].joint for n in names])
        self._lm_offset = np.array([rig.landmarks[n].position for n in names]) - rig.rest_positions[self._lm_carrier]
        self.reset()

    def _descends(self, k: int, j: int) -> bool:
        while k >= 0:
            if k == j:
                return True
            k = int(self.rig.parents[k])
        return False

    def reset(self) -> None:
        self.guard.reset()
        self.state.reset()
        self.contact.reset()
        if self.floor_source == "estimate":
            self.floor.reset()
        self._last_stamp = None
        self._last_quat = None
        self._last_result: RetargetResult | None = None
        self._pelvis0 = None
        self._leg = None
        self._leg_n = 0
        self._ankle_hist = np.full(240, np.nan)
        self._ankle_n = 0
        self._feet_measured = np.ones(2, dtype=bool)
        if not hasattr(self, "_fixed_ankle_level"):
            self._fixed_ankle_level = None

    # ----------------------------------------------------------------------------------------
    def step(self, positions: np.ndarray, confidence: np.ndarray | None = None,
             stamp: float | None = None, joint_flags: np.ndarray | None = None) -> RetargetResult:
        dt = 1.0 / 30.0
        if stamp is not None and np.isfinite(stamp):
            if self._last_stamp is not None:
                if stamp < self._last_stamp:          # time went backwards: a new take
                    self.reset()
                elif stamp > self._last_stamp:
                    dt = stamp - self._last_stamp
            self._last_stamp = stamp
        self._dt = dt
        P15, pflags, usable = self.guard(positions, confidence, dt)
        if joint_flags is not None:                   # what the upstream filter did, passed on
            pflags = pflags | (np.asarray(joint_flags, dtype=np.uint8) & _UPSTREAM)
        if not usable:
            return self._held(pflags)
        feet_measured = (pflags[list(_FEET)] & _NOT_MEASURED) == 0
        trusted_feet = feet_measured & ((pflags[list(_FEET)] & msg.FLAG_LOW_CONFIDENCE) == 0)
        if self.floor_source == "estimate" and self.floor.update(P15, trusted_feet, dt):
            self._set_up(self.floor.up)
        self._feet_measured = feet_measured
        plan = self.plan
        P = np.empty((16, 3))
        P[:15] = P15
        P[PELVIS] = 0.5 * (P15[NITE["L_HIP"]] + P15[NITE["R_HIP"]])
        flags16 = np.empty(16, dtype=np.uint8)
        flags16[:15] = pflags
        flags16[PELVIS] = pflags[NITE["L_HIP"]] | pflags[NITE["R_HIP"]]
        Pc = P @ plan.C.T
        pushed = np.zeros(2, dtype=bool)

        twist_before, seen_before = self.state.twist.copy(), self.state.seen.copy()
        L, G, pos, constrained = self._solve(Pc, dt)
        if self.hand_constraint:
            # The character has its own proportions: its hands can end up inside its torso even
            # when the performer's were outside. Push them out on the character and re-solve.
            lm = self._landmarks(G, pos)
            body = (*self.torso, self.thigh_radius)
            lm_out, inside = push_hands_out_of_body(lm, *body)
            if inside.any():
                hands, elbows = [NITE["L_HAND"], NITE["R_HAND"]], [NITE["L_ELBOW"], NITE["R_ELBOW"]]
                fore = np.linalg.norm(lm[hands] - lm[elbows], axis=1)
                for _ in range(12):     # onto the torso surface and back onto the forearm's sphere
                    d = lm_out[hands] - lm[elbows]
                    lm_out[hands] = lm[elbows] + fore[:, None] * d / np.maximum(
                        np.linalg.norm(d, axis=1), 1e-9)[:, None]
                    lm_out, again = push_hands_out_of_body(lm_out, *body, margin=1.02)
                    if not again.any():
                        break
                Pc = Pc.copy()
                for k, (j, e) in enumerate(zip(hands, elbows)):
                    if inside[k]:
                        d = lm_out[j] - lm[e]
                        Pc[j] = Pc[e] + np.linalg.norm(Pc[j] - Pc[e]) * d / max(np.linalg.norm(d), 1e-9)
                        flags16[j] |= msg.FLAG_CONSTRAINED
                self.state.twist[:] = twist_before
                self.state.seen[:] = seen_before
                L, G, pos, constrained = self._solve(Pc, dt)
                pushed |= inside

        translation, contact = self._root_translation(P, G, pos)
        pos += translation
        if self.contact_fix:
            c = self._foot_carrier
            feet_char = pos[c] + (G[c] @ self._foot_offset[:, :, None])[..., 0]
            targets, active = self.contact.targets(feet_char, self.horizontal)
            contact = self.contact.planted.copy()
            if active.any():
                self._pin_feet(L, G, pos, targets, active, feet_char)

        quat = matrices_to_quaternions(L)
        if self._last_quat is not None:               # keep quaternion signs continuous
            flip = (quat * self._last_quat).sum(axis=1) < 0
            quat[flip] *= -1.0
        self._last_quat = quat
        if flags16.any():
            jflags = np.bitwise_or.reduce(np.where(self._deps, flags16[None, :], 0), axis=1).astype(np.uint8)
        else:
            jflags = np.zeros(self.rig.n_joints, dtype=np.uint8)
        if constrained:
            jflags[constrained] |= msg.FLAG_CONSTRAINED
        if contact.any():
            for k in np.flatnonzero(contact):
                jflags[self._feet_joints[k]] |= msg.FLAG_CONTACT
        frame_flags = (int(np.bitwise_or.reduce(flags16)) if flags16.any() else 0) | (
            msg.FLAG_CONSTRAINED if constrained else 0)
        result = RetargetResult(
            rotations=quat.astype(np.float32), root_translation=translation.astype(np.float32),
            joint_flags=jflags, flags=frame_flags, global_rotations=G, positions=pos, points=Pc,
            contact=contact.copy(), hands_pushed=pushed)
        self._last_result = result
        return result

    def _solve(self, Pc: np.ndarray, dt: float):
        """Local rotations (after joint limits), global rotations, joint positions (root at rest),
        constrained joints."""
        plan = self.plan
        if self.method == "absolute":
            G, _ = solve_absolute(plan, Pc, self.state, dt)
        else:
            G, _ = solve_paper(plan, Pc, self.state)
        L = np.swapaxes(G[self._parents_safe], -1, -2) @ G
        L[self._is_root] = G[self._is_root]
        constrained = apply_joint_limits(L, self._limits)
        for j in constrained:            # a limited joint turns its whole subtree with it
            p = plan.parents[j]
            delta = G[p] @ L[j] @ G[j].T
            sub = self._subtree[j]
            G[sub] = delta @ G[sub]
        pos = self._kin.positions(G)
        return L, G, pos, constrained

    def _landmarks(self, G: np.ndarray, pos: np.ndarray) -> np.ndarray:
        """(16, 3) the character's sensor landmarks in the posed rig (character frame)."""
        c = self._lm_carrier
        return pos[c] + np.einsum("nij,nj->ni", G[c], self._lm_offset)

    def _pin_feet(self, L: np.ndarray, G: np.ndarray, pos: np.ndarray, targets: np.ndarray,
                  active: np.ndarray, feet: np.ndarray) -> None:
        """Two-bone IK (in place) for the feet the contact fix places (planted, or fading out of a
        pin): thigh and shin turn in their bend plane so the ankle lands horizontally on its
        target; the foot keeps its local rotation."""
        for k in np.flatnonzero(active):
            leg = self._legs[k]
            hip, knee = leg["upper"], leg["lower"]
            ankle = feet[k]
            target = ankle + self.horizontal @ (targets[k] - ankle)
            miss = target - ankle
            if miss @ miss < 1e-6:          # within a millimetre already: nothing to bend
                continue
            H, K = pos[hip], pos[knee]
            thigh, shin, to = K - H, ankle - K, target - H
            l1, l2, dist = math.sqrt(thigh @ thigh), math.sqrt(shin @ shin), math.sqrt(to @ to)
            D = min(max(dist, abs(l1 - l2) + 1e-6), l1 + l2 - 1e-6)
            e = to / max(dist, 1e-9)
            n = _cross3(thigh, shin)
            if n @ n < 1e-18:
                n = G[hip] @ leg["n0"]
            p = _cross3(n, e)
            p = p / max(math.sqrt(p @ p), 1e-9)
            if p @ thigh < 0:
                p = -p
            a = (l1 * l1 - l2 * l2 + D * D) / (2 * D)
            knee_new = H + a * e + math.sqrt(max(l1 * l1 - a * a, 0.0)) * p
            R1 = _min_rotation3(thigh / l1, (knee_new - H) / l1)
            R2 = _min_rotation3(R1 @ shin / l2, (H + D * e - knee_new) / l2)
            R21 = R2 @ R1
            G[hip] = R1 @ G[hip]
            sub = self._leg_subtree[k]
            G[sub] = R21 @ G[sub]
            L[hip] = G[self.rig.parents[hip]].T @ G[hip]
            L[knee] = G[hip].T @ G[knee]
            pos[sub] = knee_new + (pos[sub] - K) @ R21.T

    def _held(self, pflags: np.ndarray) -> RetargetResult:
        """No usable input: repeat the last pose (or the rest pose), flagged as held."""
        J = self.rig.n_joints
        last = self._last_result
        flag = msg.FLAG_HELD | msg.FLAG_INVALID_INPUT
        if last is None:
            G = np.tile(np.eye(3), (J, 1, 1))
            return RetargetResult(
                rotations=np.tile(np.array([1, 0, 0, 0], np.float32), (J, 1)),
                root_translation=np.zeros(3, np.float32), joint_flags=np.full(J, flag, np.uint8),
                flags=flag, global_rotations=G, positions=self.rig.rest_positions.copy(),
                points=np.full((16, 3), np.nan), contact=np.zeros(2, bool), hands_pushed=np.zeros(2, bool))
        return RetargetResult(
            rotations=last.rotations.copy(), root_translation=last.root_translation.copy(),
            joint_flags=(last.joint_flags | flag).astype(np.uint8), flags=last.flags | flag,
            global_rotations=last.global_rotations, positions=last.positions, points=last.points,
            contact=last.contact, hands_pushed=last.hands_pushed)

    # ----------------------------------------------------------------------------------------
    def _root_translation(self, P: np.ndarray, G: np.ndarray, pos: np.ndarray):
        """Root translation (character frame) and the feet-contact mask."""
        plan, up_c, up = self.plan, self.up_cam, self.rig.up
        seg = P[_LEG_TO] - P[_LEG_FROM]
        leg = 0.5 * np.sqrt((seg * seg).sum(axis=1)).sum()
        # The performer's legs do not change length: a long average (the running mean of the first
        # LEG_AVERAGE_FRAMES, then an exponential one as long), since a Kinect SDK skeleton's bones
        # wobble by centimetres over seconds and the root height would bob with them.
        self._leg_n += 1
        a = 1.0 / min(self._leg_n, LEG_AVERAGE_FRAMES)
        self._leg = leg if self._leg is None else (1.0 - a) * self._leg + a * leg
        k = plan.leg_length / max(self._leg, 1e-3)
        feet_h = P[list(_FEET)] @ up_c
        if self._fixed_ankle_level is not None:
            ankle_level = self._fixed_ankle_level
        elif self.floor_height is not None:
            ankle_level = self.floor_height + self.ankle_height
        elif self.floor_source == "estimate" and self.floor.ankle_level is not None:
            ankle_level = self.floor.ankle_level
        else:
            # 10th percentile of the lower ankle's height over the last 240 frames, refreshed
            # every 8 frames (and on each of the first 8).
            self._ankle_hist[self._ankle_n % len(self._ankle_hist)] = feet_h.min()
            self._ankle_n += 1
            if self._ankle_n <= 8 or self._ankle_n % 8 == 0:
                hist = self._ankle_hist[: min(self._ankle_n, len(self._ankle_hist))]
                q = max(int(0.1 * (len(hist) - 1)), 0)
                self._ankle_level = float(np.partition(hist, q)[q])
            ankle_level = self._ankle_level
        pelvis = P[PELVIS]
        if self._pelvis0 is None:
            self._pelvis0 = pelvis.copy()
        delta = self.horizontal @ (plan.C @ (pelvis - self._pelvis0))
        height = pelvis @ up_c - ankle_level
        target = self.pelvis_rest_h + k * delta + (plan.ankle_rest_height + k * height) * up
        pelvis_fk = pos[plan.root] + G[plan.root] @ self.pelvis_offset_rest
        translation = target - pelvis_fk
        if not self.contact_fix:
            return translation, np.zeros(2, dtype=bool)
        feet_cam_h = P[list(_FEET)] - np.outer(feet_h, up_c)
        planted = self.contact.detect(feet_h - ankle_level, feet_cam_h, self._dt, self._feet_measured)
        return translation, planted

    # ----------------------------------------------------------------------------------------
    def _set_up(self, up: np.ndarray) -> None:
        """The camera's up changed (estimated or measured): the camera → character rotation follows."""
        self.up_cam = np.asarray(up, dtype=np.float64) / np.linalg.norm(up)
        self.plan.C = camera_to_character(self.rig, self.up_cam)

    def set_floor(self, normal, offset: float, source: str = "depth") -> None:
        """Use a measured floor plane (``normal · p + offset = 0`` in the camera frame, normal up),
        e.g. /floor from depth, instead of the skeleton's estimate."""
        n = np.asarray(normal, dtype=np.float64)
        n = n / np.linalg.norm(n)
        self.floor_source = source
        self._set_up(n)
        self._fixed_ankle_level = -float(offset) + self.ankle_height

    @property
    def floor_plane(self) -> tuple[np.ndarray, float, float, str]:
        """(normal, offset, confidence, source) of the floor in use (camera frame)."""
        if self._fixed_ankle_level is not None:
            return self.up_cam.copy(), -(self._fixed_ankle_level - self.ankle_height), 1.0, self.floor_source
        level = self.floor.ankle_level if self.floor_source == "estimate" else None
        if level is None:
            level = getattr(self, "_ankle_level", None)
        offset = float("nan") if level is None else -(level - self.ankle_height)
        conf = self.floor.confidence if self.floor_source == "estimate" else 1.0
        return self.up_cam.copy(), offset, conf, "skeleton" if self.floor_source == "estimate" else self.floor_source


def _min_rotation3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``rotations.min_rotation`` for one pair of unit vectors, without the batch machinery (the
    leg IK runs for every planted foot of every frame)."""
    ax, ay, az = float(a[0]), float(a[1]), float(a[2])
    bx, by, bz = float(b[0]), float(b[1]), float(b[2])
    c = ax * bx + ay * by + az * bz
    if c < -1.0 + 1e-8:
        return min_rotation(a[None], b[None])[0]
    vx, vy, vz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
    k = 1.0 / (1.0 + c)
    return np.array([[c + vx * vx * k, -vz + vx * vy * k, vy + vx * vz * k],
                     [vz + vx * vy * k, c + vy * vy * k, -vx + vy * vz * k],
                     [-vy + vx * vz * k, vx + vy * vz * k, c + vz * vz * k]])


def _cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def retarget_sequence(rig: Rig, positions: np.ndarray, stamps: np.ndarray | None = None,
                      confidence: np.ndarray | None = None, **options) -> list[RetargetResult]:
    """Retarget (T, 15, 3) camera-frame positions; ``options`` as for :class:`Retargeter`."""
    rt = Retargeter(rig, **options)
    T = len(positions)
    stamps = np.arange(T) / 30.0 if stamps is None else stamps
    return [rt.step(positions[t], None if confidence is None else confidence[t], float(stamps[t]))
            for t in range(T)]

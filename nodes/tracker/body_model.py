"""The tracker's body model: 15 NiTE joints, capsules between them, bone-length and torso constraints.

A capsule ("sphere-swept line") body as in Ganapathi et al. ECCV 2012 and the sphere sets of Wei,
Zhang & Chai 2012: every bone of :data:`messages.joint_sets.NITE15_BONES` plus three torso
capsules (shoulder→hip on both sides, across the hips) and spheres for the head, hands and feet.
Proportions are generic adult anthropometry (Winter, *Biomechanics and Motor Control of Human
Movement*, segment lengths as fractions of body height H), built from no particular character;
:func:`scaled_template` scales them to the height measured on the depth blob.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from messages.joint_sets import J, NITE15_BONES

N_JOINTS = 15

# Standing rest pose, body frame: metres for H = 1.75, floor at y = 0, facing -z (towards the
# camera), +x = the performer's right (the camera's left).
_TEMPLATE_175 = {
    "HEAD": (0.0, 1.62, 0.0), "NECK": (0.0, 1.47, 0.0),
    "L_SHOULDER": (-0.19, 1.43, 0.0), "R_SHOULDER": (0.19, 1.43, 0.0),
    "L_ELBOW": (-0.23, 1.14, 0.0), "R_ELBOW": (0.23, 1.14, 0.0),
    "L_HAND": (-0.25, 0.87, -0.02), "R_HAND": (0.25, 0.87, -0.02),
    "TORSO": (0.0, 1.19, 0.0),
    "L_HIP": (-0.10, 0.93, 0.0), "R_HIP": (0.10, 0.93, 0.0),
    "L_KNEE": (-0.10, 0.50, -0.01), "R_KNEE": (0.10, 0.50, -0.01),
    "L_FOOT": (-0.10, 0.08, 0.02), "R_FOOT": (0.10, 0.08, 0.02),
}
TEMPLATE_HEIGHT = 1.75

# (joint a, joint b, radius at H = 1.75); a == b is a sphere
_CAPSULES_175 = [
    ("HEAD", "HEAD", 0.095), ("NECK", "HEAD", 0.055), ("NECK", "TORSO", 0.135),
    ("L_SHOULDER", "L_HIP", 0.05), ("R_SHOULDER", "R_HIP", 0.05), ("L_HIP", "R_HIP", 0.085),
    ("L_SHOULDER", "R_SHOULDER", 0.06),
    ("L_SHOULDER", "L_ELBOW", 0.048), ("L_ELBOW", "L_HAND", 0.038), ("L_HAND", "L_HAND", 0.045),
    ("R_SHOULDER", "R_ELBOW", 0.048), ("R_ELBOW", "R_HAND", 0.038), ("R_HAND", "R_HAND", 0.045),
    ("L_HIP", "L_KNEE", 0.07), ("L_KNEE", "L_FOOT", 0.048), ("L_FOOT", "L_FOOT", 0.05),
    ("R_HIP", "R_KNEE", 0.07), ("R_KNEE", "R_FOOT", 0.048), ("R_FOOT", "R_FOOT", 0.05),
]

# Pairs kept at their template distance: the bones (rigid), and the torso's shape (shoulder and
# hip width, shoulder-hip sides and diagonals: the trunk bends a little, so a lower weight).
_TORSO_PAIRS = [("L_SHOULDER", "R_SHOULDER", 1.0), ("L_HIP", "R_HIP", 1.0), ("NECK", "L_SHOULDER", 1.0),
                ("NECK", "R_SHOULDER", 1.0), ("TORSO", "L_HIP", 1.0), ("TORSO", "R_HIP", 1.0),
                ("L_SHOULDER", "L_HIP", 0.3), ("R_SHOULDER", "R_HIP", 0.3),
                ("L_SHOULDER", "R_HIP", 0.3), ("R_SHOULDER", "L_HIP", 0.3), ("NECK", "TORSO", 1.0),
                ("TORSO", "L_SHOULDER", 0.3), ("TORSO", "R_SHOULDER", 0.3)]


@dataclass
class BodyModel:
    """Capsules and distance constraints of one body, scaled to its height."""
    height: float
    rest: np.ndarray                       # (15, 3) body frame rest pose
    cap_a: np.ndarray                      # (S,) joint index of each capsule's first end
    cap_b: np.ndarray                      # (S,)
    radius: np.ndarray                     # (S,)
    pair_i: np.ndarray                     # (P,) distance constraints
    pair_j: np.ndarray
    pair_len: np.ndarray
    pair_w: np.ndarray
    limb_chains: list = field(default_factory=list)   # (root, middle, end) joints of arms and legs
    coll_limb: np.ndarray = None           # (K,) capsule kept out of capsule coll_torso
    coll_torso: np.ndarray = None
    coll_t0: np.ndarray = None             # from this share of the limb capsule on

    def copy_with_lengths(self, lengths: np.ndarray) -> "BodyModel":
        m = BodyModel(**{**self.__dict__})
        m.pair_len = lengths.copy()
        return m


def scaled_template(height: float = TEMPLATE_HEIGHT, radius_scale: float = 1.15) -> BodyModel:
    """The generic body scaled to ``height`` metres (clamped to 1.0–2.2 m)."""
    h = float(np.clip(height, 1.0, 2.2))
    s = h / TEMPLATE_HEIGHT
    rest = np.zeros((N_JOINTS, 3))
    for name, p in _TEMPLATE_175.items():
        rest[J[name]] = p
    rest *= s
    cap_a = np.array([J[a] for a, _, _ in _CAPSULES_175])
    cap_b = np.array([J[b] for _, b, _ in _CAPSULES_175])
    radius = np.array([r for _, _, r in _CAPSULES_175]) * s * radius_scale
    pairs = [(a, b, 3.0) for a, b in NITE15_BONES] + [(J[a], J[b], w) for a, b, w in _TORSO_PAIRS]
    seen, uniq = set(), []
    for a, b, w in pairs:
        key = (min(a, b), max(a, b))
        if key not in seen:
            seen.add(key)
            uniq.append((a, b, w))
    pi = np.array([a for a, _, _ in uniq])
    pj = np.array([b for _, b, _ in uniq])
    plen = np.linalg.norm(rest[pi] - rest[pj], axis=1)
    pw = np.array([w for _, _, w in uniq])
    chains = [(J["L_SHOULDER"], J["L_ELBOW"], J["L_HAND"]), (J["R_SHOULDER"], J["R_ELBOW"], J["R_HAND"]),
              (J["L_HIP"], J["L_KNEE"], J["L_FOOT"]), (J["R_HIP"], J["R_KNEE"], J["R_FOOT"])]
    names = [(a, b) for a, b, _ in _CAPSULES_175]
    torso = [names.index(c) for c in (("NECK", "TORSO"), ("L_SHOULDER", "L_HIP"), ("R_SHOULDER", "R_HIP"),
                                      ("L_HIP", "R_HIP"))]
    limbs = [(names.index(c), t0) for c, t0 in
             ((("L_SHOULDER", "L_ELBOW"), 0.6), (("L_ELBOW", "L_HAND"), 0.0), (("L_HAND", "L_HAND"), 0.0),
              (("R_SHOULDER", "R_ELBOW"), 0.6), (("R_ELBOW", "R_HAND"), 0.0), (("R_HAND", "R_HAND"), 0.0))]
    cl = np.array([c for c, _ in limbs for _ in torso])
    ct = np.array([t for _ in limbs for t in torso])
    c0 = np.array([t0 for _, t0 in limbs for _ in torso])
    return BodyModel(h, rest, cap_a, cap_b, radius, pi, pj, plen, pw, chains, cl, ct, c0)


def place(rest: np.ndarray, origin: np.ndarray, yaw: float, up=np.array([0.0, 1.0, 0.0])) -> np.ndarray:
    """Rest pose (body frame, floor at 0) turned by ``yaw`` about the up axis and moved to
    ``origin`` (the point on the floor under the body) in the camera frame, whose up is ``up``."""
    up = np.asarray(up, float) / np.linalg.norm(up)
    # a camera-frame basis with y = up, z = the camera's forward projected on the floor
    fwd = np.array([0.0, 0.0, 1.0]) - up[2] * up
    fwd /= np.linalg.norm(fwd)
    side = np.cross(up, fwd)
    c, s = np.cos(yaw), np.sin(yaw)
    x = rest[:, 0] * c + rest[:, 2] * s
    z = -rest[:, 0] * s + rest[:, 2] * c
    return origin + x[:, None] * side + rest[:, 1:2] * up + z[:, None] * fwd

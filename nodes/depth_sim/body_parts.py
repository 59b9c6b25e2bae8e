"""Body-part labels shared by every character: the legend of ``/depth/labels`` and how a rig's
joints map onto it (in the spirit of Shotton et al., CVPR 2011, whose 31 parts were painted on
the body models; here the parts follow the 15-joint skeleton, so every rig in ``rigs/`` gets the
same 14 parts without painting).

Legend (:data:`LEGEND`, index = label value): 0 ``none`` (no surface within range), 1 ``floor``,
2 ``wall``, then ``head``, ``torso`` and for each side ``upper_arm``, ``lower_arm``, ``hand``,
``upper_leg``, ``lower_leg``, ``foot`` (``l_`` / ``r_`` = the performer's own left / right).

A rig joint's part comes from the sensor bone that drives it (``rig.yaml`` ``drive``):
shoulder→elbow = upper arm, elbow→hand = lower arm, hip→knee = upper leg, knee→foot = lower leg,
neck→head = head; the joint carrying the ``HEAD`` landmark is head too; every other driven joint
(root, spine, chest, clavicles) is torso. A joint nobody drives follows its parent, except below
a lower arm (the hand and fingers) and below a lower leg (the foot and toes). A triangle's part
is the part of its dominant joint (largest summed skin weight of its three vertices).
"""

from __future__ import annotations

import numpy as np

NONE, FLOOR, WALL = 0, 1, 2
PARTS: tuple[str, ...] = (
    "head", "torso",
    "l_upper_arm", "l_lower_arm", "l_hand", "r_upper_arm", "r_lower_arm", "r_hand",
    "l_upper_leg", "l_lower_leg", "l_foot", "r_upper_leg", "r_lower_leg", "r_foot",
)
LEGEND: tuple[str, ...] = ("none", "floor", "wall") + PARTS
LABEL = {name: i for i, name in enumerate(LEGEND)}
#: First label value of a body part (label >= BODY: the pixel shows the body).
BODY = LABEL["head"]

_DRIVEN = {("NECK", "HEAD"): "head"}
for _s in ("L", "R"):
    _p = _s.lower() + "_"
    _DRIVEN.update({(f"{_s}_SHOULDER", f"{_s}_ELBOW"): _p + "upper_arm", (f"{_s}_ELBOW", f"{_s}_HAND"): _p + "lower_arm",
                    (f"{_s}_HIP", f"{_s}_KNEE"): _p + "upper_leg", (f"{_s}_KNEE", f"{_s}_FOOT"): _p + "lower_leg"})
_END_OF = {"lower_arm": "hand", "lower_leg": "foot"}


def joint_parts(rig) -> np.ndarray:
    """(J,) uint8 label of each rig joint (see the module docstring)."""
    names = rig.joint_names
    head_joint = rig.landmarks["HEAD"].joint if "HEAD" in rig.landmarks else -1
    out = np.zeros(len(names), dtype=np.uint8)
    for j, name in enumerate(names):            # parents come first
        bone = rig.drive.get(name)
        if bone is not None:
            part = _DRIVEN.get(tuple(bone), "torso")
        elif j == head_joint:
            part = "head"
        elif rig.parents[j] < 0:
            part = "torso"
        else:
            parent = LEGEND[out[rig.parents[j]]]
            side, _, kind = parent.partition("_")
            part = f"{side}_{_END_OF[kind]}" if kind in _END_OF else parent
        if j == head_joint and part == "torso":
            part = "head"
        out[j] = LABEL[part]
    return out


def face_labels(faces: np.ndarray, dense_weights: np.ndarray, parts_of_joints: np.ndarray) -> np.ndarray:
    """(F,) uint8 part of each triangle: the part of the joint with the largest summed weight
    over its vertices. ``dense_weights`` is (V, J)."""
    W = np.asarray(dense_weights, dtype=np.float32)
    dominant = np.argmax(W[faces[:, 0]] + W[faces[:, 1]] + W[faces[:, 2]], axis=1)
    return parts_of_joints[dominant].astype(np.uint8)

"""Bone names of the common conventions map to the humanoid's joints; structure decides the rest."""

from __future__ import annotations

import numpy as np
import pytest

from nodes.rig.bone_map import classify, map_bones


@pytest.mark.parametrize("name, role, side", [
    ("mixamorig:LeftUpLeg", "upperleg", "L"), ("mixamorig:LeftLeg", "lowerleg", "L"),
    ("mixamorig:RightForeArm", "lowerarm", "R"), ("mixamorig:LeftShoulder", "clavicle", "L"),
    ("mixamorig:LeftHandIndex1", None, "L"), ("LeftUpperArm", "upperarm", "L"),
    ("J_Bip_L_LowerLeg", "lowerleg", "L"), ("J_Bip_C_Hips", "hips", None),
    ("CC_Base_R_Calf", "lowerleg", "R"), ("CC_Base_L_UpperarmTwist01", None, "L"),
    ("upper_arm.L", "upperarm", "L"), ("DEF-thigh.R", "upperleg", "R"), ("shin.L", "lowerleg", "L"),
    ("upperarm01.L", "upperarm", "L"), ("wrist.R", "hand", "R"), ("UpperLeg.L", "upperleg", "L"),
    ("HeadTop_End", None, None), ("torso_joint_2", "spine", None),
])
def test_classify_conventions(name, role, side):
    got = classify(name)
    assert got[0] == role and got[1] == side


def mixamo_skeleton():
    """A Mixamo-named T-pose skeleton: (names, parents, heads)."""
    bones = [("Hips", None, [0, 1.0, 0]), ("Spine", "Hips", [0, 1.1, 0]), ("Spine1", "Spine", [0, 1.25, 0]),
             ("Spine2", "Spine1", [0, 1.38, 0]), ("Neck", "Spine2", [0, 1.5, 0]), ("Head", "Neck", [0, 1.6, 0]),
             ("HeadTop_End", "Head", [0, 1.8, 0])]
    for s, x in (("Left", 1), ("Right", -1)):
        bones += [(f"{s}Shoulder", "Spine2", [0.05 * x, 1.45, 0]), (f"{s}Arm", f"{s}Shoulder", [0.15 * x, 1.45, 0]),
                  (f"{s}ForeArm", f"{s}Arm", [0.42 * x, 1.45, 0]), (f"{s}Hand", f"{s}ForeArm", [0.66 * x, 1.45, 0]),
                  (f"{s}HandIndex1", f"{s}Hand", [0.75 * x, 1.45, 0]),
                  (f"{s}UpLeg", "Hips", [0.1 * x, 0.95, 0]), (f"{s}Leg", f"{s}UpLeg", [0.1 * x, 0.5, 0]),
                  (f"{s}Foot", f"{s}Leg", [0.1 * x, 0.08, 0]), (f"{s}ToeBase", f"{s}Foot", [0.1 * x, 0.0, 0.12])]
    names = ["mixamorig:" + b[0] for b in bones]
    index = {b[0]: i for i, b in enumerate(bones)}
    parents = np.array([-1 if b[1] is None else index[b[1]] for b in bones])
    return names, parents, np.array([b[2] for b in bones], float)


def test_mixamo_skeleton_maps_every_joint():
    names, parents, heads = mixamo_skeleton()
    found, problems = map_bones(names, parents, heads, np.array([0, 1.0, 0]))
    assert not problems
    got = {j: names[b].split(":")[1] for j, b in found.items()}
    assert got == {"hips": "Hips", "spine": "Spine", "chest": "Spine1", "neck": "Neck", "head": "Head",
                   **{f"{r}.{s[0]}": f"{s}{b}" for s in ("Left", "Right") for r, b in
                      (("clavicle", "Shoulder"), ("upperarm", "Arm"), ("lowerarm", "ForeArm"), ("hand", "Hand"),
                       ("upperleg", "UpLeg"), ("lowerleg", "Leg"), ("foot", "Foot"))}}


def test_override_and_non_humanoid():
    names, parents, heads = mixamo_skeleton()
    found, problems = map_bones(names, parents, heads, np.array([0, 1.0, 0]), overrides={"chest": "mixamorig:Spine2"})
    assert not problems and names[found["chest"]] == "mixamorig:Spine2"
    # a tail of five bones named Bone.001… is no humanoid: the missing joints are named
    chain = [f"Bone.{i:03d}" for i in range(5)]
    found, problems = map_bones(chain, np.arange(-1, 4), np.c_[np.zeros(5), np.arange(5.0), np.zeros(5)],
                                np.array([0, 1.0, 0]))
    assert "upperarm.L" in problems and "foot.R" in problems

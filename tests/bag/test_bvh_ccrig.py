"""The CC game rig's names -> NiTE-15 (nodes.bag.bvh), on a hand-built rig whose joint positions are
summed by hand here, written in three length units, and on the real retargeted CMU clips."""

from __future__ import annotations

import numpy as np
import pytest

from messages.joint_sets import J
from nodes.bag.bvh import (CMU_UNIT_M, bvh_forward_kinematics, bvh_positions_nite15, camera_transform,
                       performance_start, read_bvh, rig_style)
from nodes.errors import UserError

#: (name, parent, offset in cm): Y up, the performer's left along +x, facing +z; the CC rig's head
#: bone has +y up the head and +z forward, its eyes 8 cm up and 8 cm forward of the skull base
RIG_CM = [
    ("CC_Base_Hip", None, (0, 100, 0)),
    ("CC_Base_Pelvis", "CC_Base_Hip", (0, 0, 0)),
    ("CC_Base_L_Thigh", "CC_Base_Pelvis", (10, -3, 0)),
    ("CC_Base_L_Calf", "CC_Base_L_Thigh", (0, -45, 0)),
    ("CC_Base_L_Foot", "CC_Base_L_Calf", (0, -44, 0)),
    ("CC_Base_R_Thigh", "CC_Base_Pelvis", (-10, -3, 0)),
    ("CC_Base_R_Calf", "CC_Base_R_Thigh", (0, -45, 0)),
    ("CC_Base_R_Foot", "CC_Base_R_Calf", (0, -44, 0)),
    ("CC_Base_Waist", "CC_Base_Hip", (0, 8, 0)),
    ("CC_Base_Spine01", "CC_Base_Waist", (0, 5, 0)),
    ("CC_Base_Spine02", "CC_Base_Spine01", (0, 15, 0)),
    ("CC_Base_NeckTwist01", "CC_Base_Spine02", (0, 27, 0)),
    ("CC_Base_Head", "CC_Base_NeckTwist01", (0, 8, 0)),
    ("CC_Base_FacialBone", "CC_Base_Head", (0, 0, 0)),
    ("CC_Base_L_Eye", "CC_Base_FacialBone", (3, 8, 8)),
    ("CC_Base_R_Eye", "CC_Base_FacialBone", (-3, 8, 8)),
    ("CC_Base_L_Clavicle", "CC_Base_Spine02", (2, 21, 0)),
    ("CC_Base_L_Upperarm", "CC_Base_L_Clavicle", (16, 0, 0)),
    ("CC_Base_L_Forearm", "CC_Base_L_Upperarm", (26, 0, 0)),
    ("CC_Base_L_Hand", "CC_Base_L_Forearm", (25, 0, 0)),
    ("CC_Base_R_Clavicle", "CC_Base_Spine02", (-2, 21, 0)),
    ("CC_Base_R_Upperarm", "CC_Base_R_Clavicle", (-16, 0, 0)),
    ("CC_Base_R_Forearm", "CC_Base_R_Upperarm", (-26, 0, 0)),
    ("CC_Base_R_Hand", "CC_Base_R_Forearm", (-25, 0, 0)),
]

#: the same positions summed by hand (cm, file frame, frame 0). HEAD: on the head's +y at eye height;
#: NECK: between the shoulders; TORSO: between NECK and the hip centre (0, 97, 0)
EXPECTED_CM = {
    "HEAD": (0, 171, 0), "NECK": (0, 149, 0), "TORSO": (0, 123, 0),
    "L_SHOULDER": (18, 149, 0), "L_ELBOW": (44, 149, 0), "L_HAND": (69, 149, 0),
    "R_SHOULDER": (-18, 149, 0), "R_ELBOW": (-44, 149, 0), "R_HAND": (-69, 149, 0),
    "L_HIP": (10, 97, 0), "L_KNEE": (10, 52, 0), "L_FOOT": (10, 8, 0),
    "R_HIP": (-10, 97, 0), "R_KNEE": (-10, 52, 0), "R_FOOT": (-10, 8, 0),
}


def write_rig(path, scale: float) -> None:
    """The rig with offsets × scale; frame 0 at rest, frame 1 with the head pitched 90° forward."""
    children: dict = {}
    for name, parent, _ in RIG_CM:
        children.setdefault(parent, []).append(name)
    offset = {name: off for name, _, off in RIG_CM}
    lines, order = ["HIERARCHY"], []

    def emit(name: str, depth: int) -> None:
        pad = "  " * depth
        lines.append(f"{pad}{'ROOT' if depth == 0 else 'JOINT'} {name}")
        lines.append(pad + "{")
        lines.append(pad + "  OFFSET " + " ".join(f"{v * scale:.6f}" for v in offset[name]))
        pos = "Xposition Yposition Zposition " if depth == 0 else ""
        lines.append(pad + f"  CHANNELS {6 if depth == 0 else 3} {pos}Zrotation Yrotation Xrotation")
        order.append(name)
        for child in children.get(name, []):
            emit(child, depth + 1)
        if name not in children:
            lines.extend([pad + "  End Site", pad + "  {", pad + "    OFFSET 0 0 0", pad + "  }"])
        lines.append(pad + "}")

    emit("CC_Base_Hip", 0)
    rest = [0.0] * (3 + 3 * len(order))
    pitched = list(rest)
    pitched[3 + 3 * order.index("CC_Base_Head") + 2] = 90.0     # Xrotation: the head's +y turns to +z
    lines += ["MOTION", "Frames: 2", "Frame Time: 0.016667"]
    lines += [" ".join(f"{v:g}" for v in row) for row in (rest, pitched)]
    path.write_text("\n".join(lines) + "\n")


@pytest.mark.parametrize("scale, unit", [(1.0, 0.01), (10.0, 0.001), (0.01, 1.0)])
def test_hand_built_rig_in_cm_mm_and_m(tmp_path, scale, unit):
    path = tmp_path / "rig.bvh"
    write_rig(path, scale)
    clip = read_bvh(path)
    assert rig_style(clip.joint_names) == "ccrig" and clip.unit_m == unit
    P = bvh_positions_nite15(clip)
    assert P.shape == (2, 15, 3)
    # facing +z in the file, turned to face the sensor: file (x, y, z) -> camera (-x, y, -z), metres
    flip = np.array([-1.0, 1.0, -1.0])
    torso = np.array(EXPECTED_CM["TORSO"], dtype=float)
    for name, where in EXPECTED_CM.items():
        np.testing.assert_allclose(P[0, J[name]] - P[0, J["TORSO"]],
                                   flip * (np.array(where) - torso) * 0.01, atol=1e-9, err_msg=name)
    assert P[0, J["L_HAND"], 0] < P[0, J["R_HAND"], 0]          # performer's left at the sensor's right
    np.testing.assert_allclose(P[0, :, 1].min(), -1.0, atol=1e-9)   # lowest joint: 1 m under the sensor
    np.testing.assert_allclose(0.5 * (P[0, J["L_HIP"]] + P[0, J["R_HIP"]])[[0, 2]], [0.0, 2.5], atol=1e-9)
    # frame 1: head pitched forward, so HEAD is 8 cm in front of the skull base (towards the sensor)
    skull_base = P[0, J["HEAD"]] - [0.0, 0.08, 0.0]
    np.testing.assert_allclose(P[1, J["HEAD"]] - skull_base, [0.0, 0.0, -0.08], atol=1e-9)
    np.testing.assert_allclose(P[1, J["NECK"]], P[0, J["NECK"]], atol=1e-12)


def test_a_body_of_no_plausible_size_is_one_line_error(tmp_path):
    path = tmp_path / "tiny_rig.bvh"
    write_rig(path, 1e-4)      # legs of 0.0089 units: no unit makes an adult of that
    with pytest.raises(UserError) as err:
        read_bvh(path)
    text = str(err.value)
    assert str(path) in text and "OFFSET" in text and "legs" in text and "\n" not in text
    assert read_bvh(path, unit_m=100.0).unit_m == 100.0     # an explicit unit is taken as given


CC_CLIPS = ["002_01", "002_03", "005_03", "006_14"]


@pytest.mark.parametrize("name", ["08_09", "09_01", "131_01"])
def test_cmu_clips_keep_the_cmu_unit(shared_data, name):
    assert read_bvh(shared_data / "mocap" / "cmu" / f"{name}.bvh").unit_m == CMU_UNIT_M


@pytest.mark.parametrize("name", CC_CLIPS)
def test_real_cc_clips_head_and_start(shared_data, name):
    clip = read_bvh(shared_data / "mocap" / "cmu_ccrig" / f"{name}.bvh")
    assert rig_style(clip.joint_names) == "ccrig" and clip.unit_m == 0.01
    assert performance_start(clip) == 0          # they start mid-motion, with no T-pose reference frame
    P = bvh_positions_nite15(clip)
    R, t, s = camera_transform(clip)
    _, pos = bvh_forward_kinematics(clip)
    skull_base = s * pos[:, clip.index("CC_Base_Head")] @ R.T + t
    up = P[:, J["HEAD"]] - skull_base
    np.testing.assert_allclose(np.linalg.norm(up, axis=1), 0.0819, atol=5e-4)   # eye height, 8.19 cm
    if name.startswith("002"):                   # walk and run: the head is upright, HEAD above the neck
        assert np.mean(up[:, 1] / np.linalg.norm(up, axis=1) > np.cos(np.radians(25))) > 0.95
        assert np.all(P[:, J["HEAD"], 1] > P[:, J["NECK"], 1] + 0.15)

"""BVH parser, FK and the CMU -> NiTE-15 mapping, against the real CMU clips."""

from __future__ import annotations

import numpy as np
import pytest

from messages.joint_sets import J
from nodes.bag.bvh import (bvh_forward_kinematics, bvh_global_rotations_camera, bvh_positions_nite15,
                       performance_start, read_bvh)
from nodes.errors import UserError

CLIPS = ["08_09", "09_01", "131_01", "131_02", "131_03"]

TINY = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT Arm
  {
    OFFSET 1 0 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 2 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.5
0 0 0 0 0 0 0 0 0
1 2 3 90 0 0 0 90 0
"""


def test_tiny_file_fk_matches_hand_computation(tmp_path):
    path = tmp_path / "tiny.bvh"
    path.write_text(TINY)
    clip = read_bvh(path)
    assert clip.joint_names == ("Hips", "Arm")
    assert list(clip.parents) == [-1, 0]
    assert clip.frame_time == 0.5 and clip.n_frames == 2
    np.testing.assert_allclose(clip.end_sites[1], [0, 2, 0])
    rot, pos = bvh_forward_kinematics(clip)
    np.testing.assert_allclose(pos[0], [[0, 0, 0], [1, 0, 0]])
    # Frame 1: root at (1,2,3), rotated 90 deg about z: the arm offset +x becomes +y.
    np.testing.assert_allclose(pos[1, 1], [1, 3, 3], atol=1e-12)
    # Arm: Rz(90)·(Rz(0)·Rx(90)·Ry(0)); the end site (0,2,0) goes first to (0,0,2) then stays.
    end = pos[1, 1] + rot[1, 1] @ clip.end_sites[1]
    np.testing.assert_allclose(end, [1, 3, 5], atol=1e-12)


@pytest.mark.parametrize("text, where", [
    (TINY.replace("OFFSET 1 0 0", "OFFSET 1 zero 0"), "line 8"),
    (TINY.replace("Frames: 2", "Frames: 3"), "header says 3 frames"),
    (TINY.replace("CHANNELS 3 Zrotation", "CHANNELS 3 Qrotation"), "CHANNELS"),
    (TINY.replace("MOTION", ""), "MOTION"),
    (TINY.replace("0 0 0 0 0 0 0 0 0", "0 0 0 0 0 0 0 0"), "values per frame"),
])
def test_malformed_files_give_one_line_errors(tmp_path, text, where):
    path = tmp_path / "bad.bvh"
    path.write_text(text)
    with pytest.raises(UserError) as err:
        read_bvh(path)
    msg = str(err.value)
    assert str(path) in msg and where in msg and "\n" not in msg


@pytest.fixture(scope="module", params=CLIPS)
def clip(request, shared_data):
    return read_bvh(shared_data / "mocap" / "cmu" / f"{request.param}.bvh")


def test_nite15_positions_are_a_rigid_performer_facing_the_sensor(clip):
    p = bvh_positions_nite15(clip)
    assert p.shape == (clip.n_frames - performance_start(clip), 15, 3) and p.dtype == np.float64
    assert np.isfinite(p).all()
    # Bones that are rigid in the BVH hierarchy keep their length (metres, plausible sizes).
    for a, b in [(J["L_SHOULDER"], J["L_ELBOW"]), (J["R_ELBOW"], J["R_HAND"]),
                 (J["L_HIP"], J["L_KNEE"]), (J["R_KNEE"], J["R_FOOT"])]:
        length = np.linalg.norm(p[:, a] - p[:, b], axis=1)
        assert 0.15 < length.mean() < 0.6 and length.std() < 1e-9
    # Facing the sensor at the first frame: performer's left is camera -x, forward is -z.
    first = p[0]
    left = first[J["L_HIP"]] - first[J["R_HIP"]]
    assert left[0] < -0.1 and abs(left[2]) < 0.3 * abs(left[0])
    # Upright, 2.5 m away on average, floor 1 m under the sensor.
    assert (p[:, J["HEAD"], 1] > p[:, J["TORSO"], 1]).all()
    hip_centre = p[:, [J["L_HIP"], J["R_HIP"]]].mean(axis=1)
    np.testing.assert_allclose(hip_centre.mean(axis=0)[[0, 2]], [0.0, 2.5], atol=1e-9)
    assert -1.02 < p[..., 1].min() < -0.9


def test_standard_clips_drop_the_reference_frame(shared_data):
    for name, expected in [("08_09", 1), ("09_01", 1), ("131_01", 0)]:
        assert performance_start(read_bvh(shared_data / "mocap" / "cmu" / f"{name}.bvh")) == expected


def test_global_rotations_carry_the_bone_offsets_to_the_positions(clip):
    """The camera-frame rotations are consistent with the camera-frame positions."""
    p = bvh_positions_nite15(clip)
    rot = bvh_global_rotations_camera(clip)
    names = clip.joint_names
    upper = names.index("LeftArm" if "LeftArm" in names else "LeftShoulder")
    elbow = names.index("LeftForeArm" if "LeftForeArm" in names else "LeftElbow")
    offset = clip.offsets[elbow] * clip.unit_m
    predicted = p[:, J["L_SHOULDER"]] + rot[:, upper] @ offset
    np.testing.assert_allclose(predicted, p[:, J["L_ELBOW"]], atol=1e-9)
    assert np.allclose(np.linalg.det(rot[:, upper]), 1.0)

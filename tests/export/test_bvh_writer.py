"""The BVH writer against the project's own BVH reader (nodes/bag/bvh.py), which implements the
format independently: same hierarchy, same motion (≤ 0.01° per joint), crash-safe files."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from nodes.bag.bvh import bvh_forward_kinematics, bvh_local_rotations, read_bvh
from nodes.export.bvh_writer import BvhWriter, depth_first, quaternions_to_euler_zyx, unwrap_euler
from nodes.rig import load_rig
from nodes.rig.forward_kinematics import global_rotations_positions, quaternions_to_matrices


def random_poses(rig, T, seed=0, spread=1.5):
    rng = np.random.default_rng(seed)
    q = Rotation.random(T * rig.n_joints, random_state=rng).as_quat(scalar_first=True)
    q = Rotation.from_rotvec(Rotation.from_quat(q, scalar_first=True).as_rotvec() * spread / np.pi)
    tr = rng.normal(0, 0.5, (T, 3))
    return q.as_quat(scalar_first=True).reshape(T, rig.n_joints, 4), tr


def angle_deg(Ra, Rb):
    """Angle of Ra⁻¹·Rb per element, degrees."""
    rel = np.swapaxes(Ra, -1, -2) @ Rb
    cos = np.clip((np.trace(rel, axis1=-2, axis2=-1) - 1) / 2, -1, 1)
    return np.degrees(np.arccos(cos))


@pytest.fixture(scope="module")
def rig():
    return load_rig("rigs/makehuman/rig.yaml")


@pytest.mark.parametrize("units, unit_m", [("m", 1.0), ("cm", 0.01)])
def test_reader_gets_back_the_hierarchy_and_the_motion(rig, tmp_path, units, unit_m):
    q, tr = random_poses(rig, 50)
    path = tmp_path / "take.bvh"
    with BvhWriter(path, rig.joint_names, rig.parents, rig.rest_positions, rig.rest_tails,
                   frame_time=1 / 30, units=units) as w:
        for t in range(len(q)):
            w.write_frame(q[t], tr[t])
    clip = read_bvh(path, unit_m=unit_m)
    assert clip.n_frames == 50 and clip.frame_time == pytest.approx(1 / 30, abs=1e-9)
    assert set(clip.joint_names) == set(rig.joint_names)
    idx = [clip.index(n) for n in rig.joint_names]
    # parents name the same joints
    for j, name in enumerate(rig.joint_names):
        p = clip.parents[clip.index(name)]
        assert (rig.joint_names[rig.parents[j]] if rig.parents[j] >= 0 else None) == (clip.joint_names[p] if p >= 0 else None)
    local = bvh_local_rotations(clip)[:, idx]
    err = angle_deg(quaternions_to_matrices(q), local)
    assert err.max() <= 0.01, err.max()
    # joint world positions: the reader's forward kinematics = ours, to the written precision
    _, pos = bvh_forward_kinematics(clip)
    _, ours = global_rotations_positions(rig.parents, rig.rest_positions, q, tr)
    assert np.abs(pos[:, idx] * unit_m - ours).max() < 1e-5
    # every leaf has an End Site at its bone's tail
    leaves = [j for j in range(rig.n_joints) if not (rig.parents == j).any()]
    for j in leaves:
        end = clip.end_sites[clip.index(rig.joint_names[j])] * unit_m
        assert np.allclose(end, rig.rest_tails[j] - rig.rest_positions[j], atol=1e-6)


def test_hierarchy_is_depth_first_and_names_are_single_tokens(tmp_path):
    parents = np.array([-1, 0, 0, 1, 2, 1])
    assert depth_first(parents) == [0, 1, 3, 5, 2, 4]
    rest = np.array([[0, 1, 0], [0, 1.2, 0], [0.1, 0.9, 0], [0, 1.4, 0], [0.1, 0.5, 0], [0.2, 1.2, 0]], float)
    names = ["hip s", "spine", "leg", "head", "knee", "arm"]
    q = Rotation.random(6, random_state=1).as_quat(scalar_first=True)
    with BvhWriter(tmp_path / "t.bvh", names, parents, rest) as w:
        w.write_frame(q, np.zeros(3))
    clip = read_bvh(tmp_path / "t.bvh", unit_m=1.0)
    assert clip.joint_names == ("hip_s", "spine", "head", "arm", "leg", "knee")
    assert np.allclose(clip.offsets[clip.index("knee")], rest[4] - rest[2], atol=1e-6)


def test_euler_angles_are_continuous_across_wraps():
    # a joint turning steadily about y through ±180°, and one tumbling: no step above the motion
    t = np.linspace(0, 4 * np.pi, 400)
    rotvecs = np.stack([0.3 * np.sin(t), t, 0.2 * np.cos(3 * t)], axis=1)
    q = Rotation.from_euler("ZYX", rotvecs[:, [2, 1, 0]]).as_quat(scalar_first=True)[:, None, :]
    prev, out = None, []
    for k in range(len(q)):
        prev = unwrap_euler(quaternions_to_euler_zyx(q[k]), prev)
        out.append(prev[0])
    out = np.array(out)
    assert np.abs(np.diff(out, axis=0)).max() < 10.0
    back = Rotation.from_euler("ZYX", out, degrees=True).as_matrix()
    assert angle_deg(quaternions_to_matrices(q[:, 0]), back).max() < 1e-4   # arccos rounding near 0


def test_frames_survive_a_crash_and_the_count_never_exceeds_them(rig, tmp_path):
    q, tr = random_poses(rig, 12, seed=3)
    path = tmp_path / "crash.bvh"
    w = BvhWriter(path, rig.joint_names, rig.parents, rig.rest_positions, rig.rest_tails)
    for t in range(7):
        w.write_frame(q[t], tr[t])
    # no close(): what a SIGKILL leaves (each frame was flushed with its count)
    clip = read_bvh(path, unit_m=1.0)
    assert clip.n_frames == 7
    idx = [clip.index(n) for n in rig.joint_names]
    assert angle_deg(quaternions_to_matrices(q[:7]), bvh_local_rotations(clip)[:, idx]).max() <= 0.01
    w.set_frame_time(1 / 25)
    w.close()
    assert read_bvh(path, unit_m=1.0).frame_time == pytest.approx(0.04)


def test_bad_arguments_are_refused(rig, tmp_path):
    with pytest.raises(ValueError, match="units"):
        BvhWriter(tmp_path / "x.bvh", rig.joint_names, rig.parents, rig.rest_positions, units="inch")
    with BvhWriter(tmp_path / "x.bvh", rig.joint_names, rig.parents, rig.rest_positions) as w:
        with pytest.raises(ValueError, match="rotations"):
            w.write_frame(np.zeros((3, 4)), np.zeros(3))

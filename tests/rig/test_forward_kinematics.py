"""Forward kinematics: hand-computed poses, batching, skinning matrices, timing-independent."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from nodes.rig.forward_kinematics import (global_rotations_positions, global_transforms, inverse_bind_matrices,
                                      skinning_matrices)

# A chain root -> a -> b along +x, plus a second child of the root along +y.
PARENTS = [-1, 0, 1, 0]
REST = np.array([[0.0, 0, 0], [1.0, 0, 0], [2.0, 0, 0], [0.0, 1, 0]])


def quat(axis, deg):
    return Rotation.from_rotvec(np.radians(deg) * np.asarray(axis, float)).as_quat(scalar_first=True)


def test_identity_is_the_rest_pose():
    q = np.tile([1.0, 0, 0, 0], (4, 1))
    g = global_transforms(PARENTS, REST, q)
    np.testing.assert_allclose(g[:, :3, 3], REST)
    np.testing.assert_allclose(g[:, :3, :3], np.tile(np.eye(3), (4, 1, 1)))
    np.testing.assert_allclose(skinning_matrices(PARENTS, REST, q)[:, :, :3], np.tile(np.eye(3), (4, 1, 1)))
    np.testing.assert_allclose(skinning_matrices(PARENTS, REST, q)[:, :, 3], 0.0, atol=1e-7)


def test_local_rotations_compose_down_the_chain():
    q = np.array([quat([0, 0, 1], 90), quat([0, 0, 1], 90), [1, 0, 0, 0], [1, 0, 0, 0]])
    rot, pos = global_rotations_positions(PARENTS, REST, q, root_translation=[0, 0, 5])
    # Root turned 90° about z: a at (0,1,5); a turned another 90°: b at a + (-1,0,0).
    np.testing.assert_allclose(pos, [[0, 0, 5], [0, 1, 5], [-1, 1, 5], [-1, 0, 5]], atol=1e-12)
    np.testing.assert_allclose(rot[2], Rotation.from_euler("z", 180, degrees=True).as_matrix(), atol=1e-12)


def test_skinning_matrices_move_rest_points_rigidly_with_their_joint():
    rng = np.random.default_rng(0)
    q = Rotation.random(4, random_state=1).as_quat(scalar_first=True)
    t = rng.normal(size=3)
    M = skinning_matrices(PARENTS, REST, q, t, dtype=np.float64)
    rot, pos = global_rotations_positions(PARENTS, REST, q, t)
    for j in range(4):
        # The joint's own rest head goes to its posed head, and a point 0.3 off it keeps distance.
        np.testing.assert_allclose(M[j, :, :3] @ REST[j] + M[j, :, 3], pos[j], atol=1e-12)
        p = REST[j] + [0.3, 0.0, 0.0]
        np.testing.assert_allclose(M[j, :, :3] @ p + M[j, :, 3], pos[j] + rot[j] @ [0.3, 0, 0], atol=1e-12)
    ib = inverse_bind_matrices(REST)
    np.testing.assert_allclose(ib[:, :3, 3], -REST)


def test_batched_frames_equal_one_by_one():
    q = Rotation.random(5 * 4, random_state=2).as_quat(scalar_first=True).reshape(5, 4, 4)
    t = np.random.default_rng(3).normal(size=(5, 3))
    batch = global_transforms(PARENTS, REST, q, t)
    for f in range(5):
        np.testing.assert_allclose(batch[f], global_transforms(PARENTS, REST, q[f], t[f]), atol=1e-12)


def test_bone_lengths_are_preserved_by_any_pose():
    q = Rotation.random(4, random_state=4).as_quat(scalar_first=True)
    _, pos = global_rotations_positions(PARENTS, REST, q, [1, 2, 3])
    parents = np.array(PARENTS)
    for j in range(1, 4):
        assert np.isclose(np.linalg.norm(pos[j] - pos[parents[j]]), np.linalg.norm(REST[j] - REST[parents[j]]))


def test_matrix_quaternion_round_trip_matches_scipy_including_half_turns():
    from nodes.rig.forward_kinematics import matrices_to_quaternions, quaternions_to_matrices
    R = Rotation.random(500, random_state=5)
    extra = Rotation.from_rotvec([[np.pi, 0, 0], [0, np.pi, 0], [0, 0, np.pi], [0, 0, 0], [1e-9, 0, 0]])
    R = Rotation.concatenate([R, extra])
    expected = R.as_quat(scalar_first=True)
    expected *= np.where(expected[:, :1] < 0, -1.0, 1.0)
    got = matrices_to_quaternions(R.as_matrix())
    # q and -q are the same rotation; compare up to sign.
    assert np.minimum(np.abs(got - expected).max(axis=1), np.abs(got + expected).max(axis=1)).max() < 1e-12
    np.testing.assert_allclose(quaternions_to_matrices(got), R.as_matrix(), atol=1e-12)


def test_joint_positions_from_global_rotations_equals_walking_the_tree():
    from nodes.rig.forward_kinematics import joint_positions
    q = Rotation.random(3 * 4, random_state=6).as_quat(scalar_first=True).reshape(3, 4, 4)
    rot, pos = global_rotations_positions(PARENTS, REST, q, [[0, 0, 1]] * 3)
    walked = np.empty_like(pos)
    for f in range(3):
        walked[f, 0] = REST[0] + [0, 0, 1]
        for j in range(1, 4):
            p = PARENTS[j]
            walked[f, j] = walked[f, p] + rot[f, p] @ (REST[j] - REST[p])
    np.testing.assert_allclose(joint_positions(PARENTS, REST, rot, [[0, 0, 1]] * 3), walked, atol=1e-12)

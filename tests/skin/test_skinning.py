import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from nodes.skin.dqs import DualQuaternionSkinner, matrices_to_dual_quaternions
from nodes.skin.lbs import LinearBlendSkinner

from .meshes import tube

SKINNERS = [LinearBlendSkinner, DualQuaternionSkinner]


def rigid(rotvec, translation, pivot=(0, 0, 0)):
    """3×4 matrix rotating about ``pivot`` then translating."""
    R = Rotation.from_rotvec(rotvec).as_matrix()
    p = np.asarray(pivot, float)
    M = np.zeros((3, 4))
    M[:, :3] = R
    M[:, 3] = p - R @ p + translation
    return M


def random_influences(n, J, seed=0):
    rng = np.random.default_rng(seed)
    idx = np.stack([rng.choice(J, 4, replace=False) for _ in range(n)])
    w = rng.random((n, 4))
    w = -np.sort(-w, axis=1)
    return idx, w / w.sum(1, keepdims=True)


@pytest.mark.parametrize("Skinner", SKINNERS)
def test_rest_pose_gives_rest_vertices_as_a_new_float32_array(Skinner):
    V = np.random.default_rng(0).normal(size=(500, 3))
    idx, w = random_influences(500, 6)
    sk = Skinner(V, idx, w, 6)
    out, normals = sk(np.tile(np.eye(4)[:3], (6, 1, 1)))
    assert out.dtype == np.float32 and out.shape == (500, 3) and out.flags.c_contiguous
    assert normals is None
    np.testing.assert_allclose(out, V, atol=1e-5)
    out2, _ = sk(np.tile(np.eye(4)[:3], (6, 1, 1)))
    assert out2 is not out and not np.shares_memory(out, out2)


@pytest.mark.parametrize("Skinner", SKINNERS)
def test_single_influence_moves_rigidly_with_its_joint(Skinner):
    rng = np.random.default_rng(1)
    V = rng.normal(size=(300, 3))
    N = rng.normal(size=(300, 3))
    N /= np.linalg.norm(N, axis=1, keepdims=True)
    J = 5
    joint = np.arange(300) % J
    idx = np.column_stack([joint, (joint + 1) % J, (joint + 2) % J, (joint + 3) % J])
    w = np.zeros((300, 4))
    w[:, 0] = 1
    rots = Rotation.random(J, random_state=2)
    M = np.stack([rigid(rots[j].as_rotvec(), rng.normal(size=3), rng.normal(size=3)) for j in range(J)])
    out, normals = Skinner(V, idx, w, J, rest_normals=N)(M, normals=True)
    np.testing.assert_allclose(out, np.einsum("vij,vj->vi", M[joint, :, :3], V) + M[joint, :, 3], atol=2e-5)
    np.testing.assert_allclose(normals, rots[joint].apply(N), atol=2e-5)


def test_lbs_blends_matrices_linearly():
    rng = np.random.default_rng(3)
    V = rng.normal(size=(400, 3))
    idx, w = random_influences(400, 7)
    M = rng.normal(size=(7, 3, 4))
    out, _ = LinearBlendSkinner(V, idx, w, 7)(M)
    expected = np.zeros((400, 3))
    for k in range(4):                           # Σ_k w_k (M_k v) — per influence, no blending of matrices
        Mk = M[idx[:, k]]
        expected += w[:, k, None] * (np.einsum("vij,vj->vi", Mk[:, :, :3], V) + Mk[:, :, 3])
    np.testing.assert_allclose(out, expected, atol=1e-4)


def test_dqs_half_blend_of_two_rotations_about_one_axis_is_the_half_rotation():
    # DQS interpolates rigid motions: 50/50 of 0° and θ about the same axis is a rotation by θ/2,
    # so the distance from the axis is kept; LBS lands on the chord, at cos(θ/2) of the radius.
    theta = np.radians(120)
    V = np.array([[1.0, 0.0, 0.0], [0.0, 2.0, 0.5]])
    idx = np.array([[0, 1, 0, 0]] * 2)
    w = np.array([[0.5, 0.5, 0, 0]] * 2)
    M = np.stack([rigid([0, 0, 0], [0, 0, 0]), rigid([0, 0, theta], [0, 0, 0])])
    dqs, _ = DualQuaternionSkinner(V, idx, w, 2)(M)
    lbs, _ = LinearBlendSkinner(V, idx, w, 2)(M)
    np.testing.assert_allclose(dqs, Rotation.from_rotvec([0, 0, theta / 2]).apply(V), atol=1e-5)
    np.testing.assert_allclose(np.linalg.norm(lbs[:, :2], axis=1),
                               np.cos(theta / 2) * np.linalg.norm(V[:, :2], axis=1), atol=1e-5)


def test_dqs_aligns_antipodal_quaternions():
    # a rotation of 350° is the same as -10°; blending with the identity must not flip through 180°
    V = np.array([[1.0, 0.0, 0.0]])
    idx = np.array([[0, 1, 0, 0]])
    w = np.array([[0.5, 0.5, 0, 0]])
    M = np.stack([rigid([0, 0, 0], [0, 0, 0]), rigid([0, 0, np.radians(-10)], [0, 0, 0])])
    dq = matrices_to_dual_quaternions(M)
    assert np.allclose(np.linalg.norm(dq[:, :4], axis=1), 1)
    out, _ = DualQuaternionSkinner(V, idx, w, 2)(M)
    np.testing.assert_allclose(out, Rotation.from_rotvec([0, 0, np.radians(-5)]).apply(V), atol=1e-5)


def test_twist_candy_wrapper_lbs_collapses_dqs_keeps_the_radius():
    # a forearm-like tube twisted 90° about its own axis, weights ramping across the wrist
    V, _ = tube(radius=0.03, length=0.3, n_around=24, n_along=31, capped=False)
    z = V[:, 2]
    w_hand = np.clip((z + 0.05) / 0.1, 0, 1)
    idx = np.column_stack([np.zeros(len(V), int), np.ones(len(V), int), np.zeros((len(V), 2), int)])
    w = np.column_stack([1 - w_hand, w_hand, np.zeros((len(V), 2))])
    M = np.stack([rigid([0, 0, 0], [0, 0, 0]), rigid([0, 0, np.radians(90)], [0, 0, 0])])
    mid = np.abs(z) < 1e-9
    r_lbs = np.linalg.norm(LinearBlendSkinner(V, idx, w, 2)(M)[0][mid, :2], axis=1)
    r_dqs = np.linalg.norm(DualQuaternionSkinner(V, idx, w, 2)(M)[0][mid, :2], axis=1)
    np.testing.assert_allclose(r_lbs, 0.03 * np.cos(np.radians(45)), rtol=1e-4)
    np.testing.assert_allclose(r_dqs, 0.03, rtol=1e-4)

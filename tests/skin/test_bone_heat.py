import numpy as np
import pytest
import trimesh

from nodes.skin.bone_heat import (HEAT_CONSTANT, bone_heat_weights, point_segment_distances,
                                      top_influences)

from .meshes import box, sphere, tube


def two_bone_tube(radius=0.1):
    V, F = tube(radius=radius, length=2.0, n_around=32, n_along=201)
    heads = np.array([[0, 0, -0.95], [0, 0, 0.0]])
    tails = np.array([[0, 0, 0.0], [0, 0, 0.95]])
    return V, F, heads, tails


def assert_valid(W, n_vertices, n_bones):
    assert W.shape == (n_vertices, n_bones)
    assert np.isfinite(W).all()
    assert (W >= 0).all()
    np.testing.assert_allclose(W.sum(1), 1.0, atol=1e-9)


@pytest.mark.parametrize("c", [1.0, HEAT_CONSTANT])
def test_tube_weights_follow_the_screened_poisson_solution(c):
    # On a tube of radius r, an axially symmetric weight obeys -w'' + (c/r²)(w - p) = 0:
    # across the joint w_B(z) = 1 - exp(-k z)/2 for z > 0, exp(k z)/2 for z < 0, k = √c / r.
    r = 0.1
    V, F, heads, tails = two_bone_tube(r)
    W = bone_heat_weights(V, F, heads, tails, heat_constant=c, threshold=0.0)
    assert_valid(W, len(V), 2)
    z = V[:, 2]
    k = np.sqrt(c) / r
    expected = np.where(z > 0, 1 - 0.5 * np.exp(-k * z), 0.5 * np.exp(k * z))
    near = (np.abs(z) < 0.5) & (np.linalg.norm(V[:, :2], axis=1) > r / 2)
    assert np.abs(W[near, 1] - expected[near]).max() < 0.01   # a wrong c is off by 0.1
    ring0 = np.abs(z) < 1e-9
    np.testing.assert_allclose(W[ring0, 1], 0.5, atol=0.02)


def test_threshold_zeroes_small_weights_and_top_influences_renormalise():
    V, F, heads, tails = two_bone_tube()
    W = bone_heat_weights(V, F, heads, tails, threshold=0.05)
    assert ((W == 0) | (W >= 0.05 - 1e-12)).all()
    idx, w = top_influences(np.column_stack([W, np.zeros(len(W)), W * 0.1]), k=4)
    assert idx.shape == (len(V), 4) and w.dtype == np.float32
    np.testing.assert_allclose(w.sum(1), 1.0, atol=1e-6)
    assert (np.diff(w, axis=1) <= 1e-7).all()           # sorted, dominant first


def test_point_segment_distances():
    d, t = point_segment_distances(np.array([[0.5, 1.0, 0], [2, 0, 0], [-1, 0, 0]]),
                                   np.array([[0, 0, 0.0], [3, 0, 0]]), np.array([[1, 0, 0.0], [3, 0, 0]]))
    np.testing.assert_allclose(d[:, 0], [1, 1, 1])
    np.testing.assert_allclose(t[:, 0], [0.5, 1, 0])
    np.testing.assert_allclose(d[:, 1], [np.hypot(2.5, 1), 1, 4])      # a zero-length segment is a point


def test_nearest_bone_hidden_behind_the_surface_is_not_used():
    # Box A with its bone near its far end; bone B sits inside box B, just beyond A's right face.
    # A's right-face vertices are nearer to bone B, but that segment crosses B's wall.
    Va, Fa = box([0, 0, 0], [1, 1, 1], subdivisions=3)
    Vb, Fb = box([1.1, 0, 0], [1.5, 1, 1], subdivisions=1)
    V = np.vstack([Va, Vb])
    F = np.vstack([Fa, Fb + len(Va)])
    heads = np.array([[0.1, 0.5, 0.4], [1.3, 0.5, 0.4]])
    tails = np.array([[0.1, 0.5, 0.6], [1.3, 0.5, 0.6]])
    W = bone_heat_weights(V, F, heads, tails)
    assert_valid(W, len(V), 2)
    right_face_of_a = np.flatnonzero(np.isclose(V[:, 0], 1.0))
    assert (W[right_face_of_a, 0] > 0.99).all()
    assert (W[len(Va):, 1] > 0.99).all()


def test_seam_split_copies_get_identical_weights_as_the_welded_surface():
    V, F, heads, tails = two_bone_tube()
    # split every vertex of the z > 0.3 half into its own copy along a seam (as glTF exporters do)
    seam = np.flatnonzero(V[:, 2] > 0.3)
    copy = np.arange(len(V))
    copy[seam] = len(V) + np.arange(len(seam))
    F_split = F.copy()
    upper_faces = (V[F][:, :, 2] > 0.3).all(1)
    F_split[upper_faces] = copy[F[upper_faces]]
    V_split = np.vstack([V, V[seam]])
    W_ref = bone_heat_weights(V, F, heads, tails)
    W = bone_heat_weights(V_split, F_split, heads, tails)
    np.testing.assert_allclose(W[: len(V)], W_ref, atol=1e-9)
    np.testing.assert_allclose(W[len(V):], W_ref[seam], atol=1e-9)


# ---- robustness: finite weights that sum to 1, or a clear error ---------------------------------

def body_like():
    V, F, heads, tails = two_bone_tube()
    return V, F, heads, tails


def test_mesh_with_a_hole():
    V, F, heads, tails = body_like()
    centre = F[np.argmin(np.abs(V[F].mean(1)[:, 2] - 0.4))]
    keep = np.ones(len(F), bool)
    keep[np.linalg.norm(V[F].mean(1) - V[centre].mean(0), axis=1) < 0.05] = False
    assert (~keep).sum() >= 4
    W = bone_heat_weights(V, F[keep], heads, tails)
    assert_valid(W, len(V), 2)
    assert W[V[:, 2] > 0.3, 1].min() > 0.9


def test_mesh_in_two_pieces_both_get_weights():
    V1, F1 = sphere(3, radius=0.3)
    V2, F2 = sphere(3, radius=0.3)
    V2 = V2 + [2.0, 0, 0]
    V = np.vstack([V1, V2])
    F = np.vstack([F1, F2 + len(V1)])
    heads = np.array([[-0.1, 0, 0], [1.9, 0, 0]])
    tails = np.array([[0.1, 0, 0], [2.1, 0, 0]])
    W = bone_heat_weights(V, F, heads, tails)
    assert_valid(W, len(V), 2)
    assert (W[: len(V1), 0] > 0.99).all() and (W[len(V1):, 1] > 0.99).all()


def test_piece_that_sees_no_bone_falls_back_to_the_nearest_bone():
    V1, F1 = sphere(3, radius=0.3)
    V2, F2 = sphere(2, radius=0.1)          # a loose "eyeball" outside, no bone inside it
    V2 = V2 + [0.0, 0.6, 0]
    V = np.vstack([V1, V2])
    F = np.vstack([F1, F2 + len(V1)])
    heads = np.array([[0, -0.1, 0], [0, 0.1, 0]])
    tails = np.array([[0, 0.0, 0], [0, 0.2, 0]])
    W = bone_heat_weights(V, F, heads, tails)
    assert_valid(W, len(V), 2)
    assert W[len(V1):, 1].min() > 0.9


def test_degenerate_triangles():
    V, F, heads, tails = body_like()
    n = len(V)
    V = np.vstack([V, (V[F[5, 0]] + V[F[5, 1]]) / 2, V[F[9, 0]]])
    F = np.vstack([F, [F[5, 0], F[5, 1], n], [F[9, 0], F[9, 1], n + 1], [F[7, 0], F[7, 0], F[7, 1]]])
    W = bone_heat_weights(V, F, heads, tails, weld=False)
    assert_valid(W, len(V), 2)


def test_non_manifold_edge():
    V, F, heads, tails = body_like()
    a, b = F[100, 0], F[100, 1]                  # add a fin: a third triangle on an existing edge
    fin = (V[a] + V[b]) / 2 + [0.3, 0.0, 0.0]
    V = np.vstack([V, fin])
    F = np.vstack([F, [a, b, len(V) - 1]])
    assert not trimesh.Trimesh(V, F, process=False).is_watertight
    W = bone_heat_weights(V, F, heads, tails)
    assert_valid(W, len(V), 2)


def test_vertices_in_no_face_take_their_nearest_bone():
    V, F, heads, tails = body_like()
    V = np.vstack([V, [[0, 0, 0.8], [0, 0, -0.8]]])
    W = bone_heat_weights(V, F, heads, tails)
    assert_valid(W, len(V), 2)
    np.testing.assert_allclose(W[-2:], [[0, 1], [1, 0]])


def test_bad_input_is_one_clear_error():
    V, F, heads, tails = body_like()
    with pytest.raises(ValueError, match="face indices"):
        bone_heat_weights(V, F + len(V), heads, tails)
    with pytest.raises(ValueError, match="not finite"):
        bone_heat_weights(np.where(V == V[0], np.nan, V), F, heads, tails)


def test_joint_owning_several_segments_and_a_joint_without_one():
    V, F, heads, tails = body_like()
    heads3 = np.vstack([heads, [[0, 0, 0.5]]])
    tails3 = np.vstack([tails, [[0, 0, 0.95]]])
    W = bone_heat_weights(V, F, heads3, tails3, segment_bone=[0, 2, 2], n_bones=3)
    assert_valid(W, len(V), 3)
    assert (W[:, 1] == 0).all()
    assert W[V[:, 2] > 0.3, 2].min() > 0.9


def test_facing_distance_grows_for_surfaces_turned_away_from_the_bone():
    P = np.array([[0, 1.0, 0], [0, 1.0, 0], [0, 1.0, 0]])
    N = np.array([[0, 1.0, 0], [1.0, 0, 0], [0, -1.0, 0]])      # facing away from, across, towards
    d, _ = point_segment_distances(P, np.array([[-1, 0, 0.0]]), np.array([[1, 0, 0.0]]), normals=N)
    np.testing.assert_allclose(d[:, 0], [1 / 1.0005, 1 / 0.5005, 1 / 0.0005])


import numpy as np
import scipy.sparse as sp

from nodes.skin.laplacian import cotangent_laplacian, nondegenerate_faces, vertex_areas

from .meshes import sphere


def grid(n=9, jitter=0.0, seed=0):
    x, y = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))
    V = np.column_stack([x.ravel(), y.ravel(), np.zeros(n * n)])
    rng = np.random.default_rng(seed)
    interior = (V[:, 0] > 0) & (V[:, 0] < 1) & (V[:, 1] > 0) & (V[:, 1] < 1)
    V[interior, :2] += jitter / n * rng.uniform(-1, 1, (interior.sum(), 2))
    F = []
    for i in range(n - 1):
        for j in range(n - 1):
            a = i * n + j
            F += [(a, a + 1, a + n + 1), (a, a + n + 1, a + n)]
    return V, np.array(F), interior


def test_symmetric_psd_rows_sum_to_zero():
    V, F = sphere(3)
    L = cotangent_laplacian(V, F)
    assert abs(L - L.T).max() < 1e-12
    assert np.abs(np.asarray(L.sum(1))).max() < 1e-10
    x = np.random.default_rng(1).normal(size=len(V))
    assert x @ (L @ x) > 0


def test_linear_functions_are_harmonic_on_a_flat_irregular_mesh():
    V, F, interior = grid(jitter=0.3)
    L = cotangent_laplacian(V, F)
    f = 2.0 * V[:, 0] - 3.0 * V[:, 1] + 0.5
    assert np.abs((L @ f)[interior]).max() < 1e-10


def test_area_normalised_laplacian_of_sphere_harmonic():
    # z is a degree-1 spherical harmonic: Δz = -2z on the unit sphere
    V, F = sphere(5)
    L = cotangent_laplacian(V, F)
    M = vertex_areas(V, F)
    lap_z = -(L @ V[:, 2]) / M
    assert abs(M.sum() - 4 * np.pi) < 0.01
    assert np.median(np.abs(lap_z + 2 * V[:, 2])) < 0.01


def test_degenerate_triangles_are_skipped_not_nan():
    V, F = sphere(2)
    n = len(V)
    V = np.vstack([V, V[F[0, 0]], (V[F[0, 0]] + V[F[0, 1]]) / 2])
    F = np.vstack([F, [F[0, 0], F[0, 1], n + 1], [F[0, 0], n, F[0, 1]]])   # collinear, coincident
    mask = nondegenerate_faces(V, F)
    assert mask[:-2].all() and not mask[-2:].any()
    L = cotangent_laplacian(V, F)
    assert np.isfinite(L.data).all()
    assert sp.issparse(L)

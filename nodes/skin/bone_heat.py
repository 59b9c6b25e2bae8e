"""Automatic bone weights by heat equilibrium — Baran & Popović 2007, "Automatic rigging and
animation of 3D characters" (SIGGRAPH; the "Pinocchio" attachment, §4).

For each bone i, the weight field wᵢ over the surface solves the screened Poisson equation

    (−Δ + H) wᵢ = H pᵢ

where Δ is the area-normalised cotangent Laplacian (:mod:`nodes.skin.laplacian`),
``H_jj = k_j · c / d_j²`` with d_j the distance from vertex j to its nearest bone and k_j the
number of bones tied at that distance (within a relative ``tie_tol``) that are *visible* from it
(:mod:`nodes.skin.visibility`), and ``pᵢ(j) = 1/k_j`` if bone i is one of them, else 0. A
vertex whose nearest bone is hidden gets H = 0 (no farther bone stands in: Blender's rule, and
measurably closer to artists' weights than Pinocchio's nearest-*visible*-bone on fingers). Multiplying by the
mass matrix M makes the system symmetric: ``(L + M H) wᵢ = M H pᵢ``. The matrix is the same for
every bone: it is factored once (SuperLU, COLAMD ordering) and back-solved for all bones at once.

**c = 8** (``HEAT_CONSTANT``) against the area-normalised Laplacian (Pinocchio's is ≈ 3,
libigl's 1, Blender's 4 in this normalisation). On a tube of radius r around a joint the weight
falls off as exp(−√c · z / r) along the tube: larger c, sharper joints. Distances are *facing*
distances (``facing=True``, see :func:`point_segment_distances`): d / ½(1.001 + cos θ), θ between
the vertex normal and the direction from the bone, so a surface turned away from a bone (the face,
seen from the neck) does not take it. Measured against the artists' weights over 97 retargeted
mocap poses (``tests/benchmarks/bench_characters.py``; deformation mean / p95 mm):

=========================  ==============  ==============  ==============  ===================
c                           MakeHuman       Male Base Mesh  RiggedFigure    Witch (body)
=========================  ==============  ==============  ==============  ===================
4                           1.71 / 9.14     1.20 / 7.36     5.49 / 26.1     0.88 / 3.90
6                           1.53 / 8.54     1.14 / 6.18     5.84 / 27.9     0.95 / 4.13
8                           1.47 / 8.28     1.20 / 6.57     6.17 / 29.5     1.04 / 5.01
Blender 3.4 bone heat       1.5 / 8.8       2.3 / 13.6      9.7 / 46.5      fails (no weights)
=========================  ==============  ==============  ==============  ===================

c = 8 is the smallest value tried at or below Blender on every character.

Behaviour on imperfect meshes (documented and tested):

* seam-split vertices are welded by position first (:func:`~nodes.skin.mesh_cleanup.weld_vertices`),
  so split copies get identical weights and the body is solved as the closed surface it is;
* several pieces: the block-diagonal system is solved for every connected component at once; a
  piece from which no bone is visible (a loose eyeball, a hat) ignores visibility, so it still
  gets its nearest bones instead of the empty weights Blender gives every group in that case;
* holes: boundary edges are natural (zero-flux) boundaries; rays may pass through a hole, which
  can only make more bones visible;
* non-manifold edges: every triangle on the edge adds its cotangents; the solve is unaffected;
* degenerate (zero-area) triangles are skipped in the Laplacian; a vertex left in no valid
  triangle takes the weights of its nearest bone(s) directly;
* vertices lying on a bone (d = 0) use d = ``1e-6`` × bbox diagonal.

After solving: clip to [0, 1], zero weights below ``threshold``, renormalise; a vertex left
with no weight gets its nearest bone. A mesh of several pieces then gives each piece the weights
its role calls for (``accessories=True``, :mod:`nodes.skin.accessories`): pieces around the
body (clothes) take the body's weights, rigid pieces (hat, hair, pouches) one bone. :func:`top_influences` then keeps the 4 largest.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from .laplacian import cotangent_laplacian, nondegenerate_faces, vertex_areas
from .mesh_cleanup import face_components, vertex_normals, weld_vertices
from .visibility import MeshOccluder

__all__ = ["HEAT_CONSTANT", "bone_heat_weights", "point_segment_distances", "top_influences"]

HEAT_CONSTANT = 8.0
TIE_TOLERANCE = 1e-4
WEIGHT_THRESHOLD = 0.01
FACING = True

Progress = Callable[[str], None]


def point_segment_distances(P: np.ndarray, heads: np.ndarray, tails: np.ndarray,
                            normals: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Distances (N,S) from points P (N,3) to segments heads→tails (S,3), and the parameter
    t ∈ [0,1] (N,S) of each closest point ``heads + t (tails − heads)``. Zero-length segments are
    points. One pass over (N,3) arrays per segment: no (N,S,3) temporaries.

    With unit ``normals`` (N,3), a distance is divided by ½(1.001 + cos θ), θ between the normal
    and the direction from the bone to the point: a surface facing away from a bone is farther
    from it (Blender's bone-heat refinement), so the face goes with the head rather than the
    neck below it."""
    P = np.asarray(P, dtype=np.float64)
    dist = np.empty((len(P), len(heads)))
    param = np.zeros((len(P), len(heads)))
    for s, (h, tl) in enumerate(zip(heads, tails)):
        d = tl - h
        len2 = float(d @ d)
        rel = P - h
        if len2 > 0:
            param[:, s] = np.clip((rel @ d) / len2, 0.0, 1.0)
            rel -= param[:, s, None] * d
        dist[:, s] = np.sqrt(np.einsum("ij,ij->i", rel, rel))
        if normals is not None:
            cos = np.einsum("ij,ij->i", rel, normals) / np.maximum(dist[:, s], 1e-300)
            dist[:, s] /= 0.5 * (1.001 + cos)
    return dist, param


def _nearest_visible(V, bone_dist, bone_point, occluder, tie_tol, use_visibility):
    """Per vertex: the distance to its nearest bone(s) if at least one of them is visible (else
    inf), and the (V,B) indicator of the visible bones tied at that distance. A hidden nearest
    bone is not replaced by a farther visible one (Blender's rule): the vertex then gets no
    heat and takes its weights from diffusion, which keeps a finger from taking the forearm.
    ``bone_point(vertices, bones)`` gives the (K,3) closest points of those pairs; with no
    ``occluder`` every bone counts as visible."""
    nearest = bone_dist.min(1)
    tied = bone_dist <= (nearest * (1 + tie_tol))[:, None]
    if occluder is not None:
        vi, bi = np.nonzero(tied & use_visibility[:, None])
        tied[vi, bi] = occluder.segments_clear(bone_point(vi, bi), V[vi])
    best = np.where(tied.any(1), nearest, np.inf)
    return best, tied


def bone_heat_weights(
    V: np.ndarray,
    F: np.ndarray,
    heads: np.ndarray,
    tails: np.ndarray,
    segment_bone: np.ndarray | None = None,
    n_bones: int | None = None,
    *,
    heat_constant: float = HEAT_CONSTANT,
    tie_tol: float = TIE_TOLERANCE,
    threshold: float = WEIGHT_THRESHOLD,
    weld: bool = True,
    facing: bool = FACING,
    accessories: bool = True,
    progress: Progress | None = None,
) -> np.ndarray:
    """Heat-equilibrium bone weights, (V, n_bones) float64, rows summing to 1.

    ``heads``/``tails`` (S,3) are bone segments in the mesh's units; ``segment_bone`` (S,) says
    which influence each segment belongs to (default: segment s is bone s) — a joint with several
    children owns several segments. Bones without a segment get an all-zero column.
    """
    step = progress or (lambda stage: None)
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64).reshape(-1, 3)
    heads = np.asarray(heads, dtype=np.float64).reshape(-1, 3)
    tails = np.asarray(tails, dtype=np.float64).reshape(-1, 3)
    seg_bone = np.arange(len(heads)) if segment_bone is None else np.asarray(segment_bone, dtype=np.int64)
    n_bones = int(seg_bone.max()) + 1 if n_bones is None else int(n_bones)
    if len(V) == 0 or len(heads) == 0:
        raise ValueError("bone_heat_weights needs at least one vertex and one bone segment")
    if not (np.isfinite(V).all() and np.isfinite(heads).all() and np.isfinite(tails).all()):
        raise ValueError("vertex or bone coordinates are not finite")
    if F.size and (F.min() < 0 or F.max() >= len(V)):
        raise ValueError(f"face indices must lie in [0, {len(V)})")

    if weld:
        Vw, Fw, inverse = weld_vertices(V, F)
    else:
        Vw, Fw, inverse = V, F, np.arange(len(V))
    Fw = Fw[nondegenerate_faces(Vw, Fw)]
    n = len(Vw)
    diag = float(np.linalg.norm(Vw.max(0) - Vw.min(0))) or 1.0
    step("distances")

    # distance from each vertex to each bone (min over the bone's segments) and the closest point
    normals = None
    if facing and len(Fw):
        normals = vertex_normals(Vw, Fw)
    seg_dist, seg_t = point_segment_distances(Vw, heads, tails, normals)
    bone_dist = np.full((n, n_bones), np.inf)
    bone_seg = np.zeros((n, n_bones), dtype=np.int64)       # the segment of each bone nearest each vertex
    for b in np.unique(seg_bone):
        segs = np.flatnonzero(seg_bone == b)
        k = seg_dist[:, segs].argmin(1)
        bone_seg[:, b] = segs[k]
        bone_dist[:, b] = seg_dist[np.arange(n), segs[k]]
    has_bone = np.isfinite(bone_dist[0])

    def bone_point(vi, bi):
        s_ = bone_seg[vi, bi]
        return heads[s_] + seg_t[vi, s_, None] * (tails[s_] - heads[s_])

    step("visibility")
    occluder = MeshOccluder(Vw, Fw) if len(Fw) else None
    n_comp, comp = face_components(n, Fw) if len(Fw) else (n, np.arange(n))
    in_face = np.zeros(n, dtype=bool)
    in_face[Fw.ravel()] = True
    use_vis = in_face.copy()
    best, tied = _nearest_visible(Vw, bone_dist, bone_point, occluder, tie_tol, use_vis)
    # pieces from which no bone is visible fall back to plain nearest bones
    blind = np.zeros(n_comp, dtype=bool)
    blind[np.unique(comp[in_face])] = True
    blind[np.unique(comp[np.isfinite(best)])] = False
    if blind.any():
        redo = blind[comp]
        b2, t2 = _nearest_visible(Vw[redo], bone_dist[redo], None, None, tie_tol, None)
        best[redo], tied[redo] = b2, t2

    k = tied.sum(1)
    d = np.maximum(best, 1e-6 * diag)
    H = np.where(np.isfinite(best), k * heat_constant / d ** 2, 0.0)
    P = tied / np.maximum(k, 1)[:, None]

    step("factorise")
    W = np.zeros((n, n_bones))
    solve = in_face
    if solve.any():
        ids = np.flatnonzero(solve)
        remap = np.full(n, -1)
        remap[ids] = np.arange(len(ids))
        Fs = remap[Fw]
        L = cotangent_laplacian(Vw[ids], Fs, degenerate_tol=0.0)
        MH = vertex_areas(Vw[ids], Fs) * H[ids]
        A = (L + sp.diags(MH)).tocsc()
        try:
            lu = splu(A, permc_spec="COLAMD")
        except RuntimeError as e:   # "Factor is exactly singular": nothing should get here
            raise ValueError(f"the heat system of this mesh is singular ({e})") from None
        step("solve")
        cols = np.flatnonzero(has_bone)
        W[np.ix_(ids, cols)] = lu.solve(np.ascontiguousarray(MH[:, None] * P[ids][:, cols]))
    W[~solve] = P[~solve]

    step("normalise")
    np.clip(W, 0.0, 1.0, out=W)
    W[W < threshold] = 0.0
    total = W.sum(1)
    empty = total <= 0
    if empty.any():   # a vertex diffusion left with nothing: its nearest bone(s)
        nearest = bone_dist[empty] <= bone_dist[empty].min(1, keepdims=True) * (1 + tie_tol)
        W[empty] = nearest
        total[empty] = nearest.sum(1)
    W /= total[:, None]
    if accessories and n_comp > 1:
        # separate pieces: layers take the body's weights, rigid pieces one bone
        step("accessories")
        from .accessories import accessory_weights
        W = accessory_weights(Vw, Fw, W, comp, n_comp, heads, tails)
    return W[inverse]


def top_influences(W: np.ndarray, k: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """The ``k`` largest weights per row, renormalised: ``(indices (V,k) int32, weights (V,k)
    float32)``, sorted by decreasing weight (column 0 is the dominant bone). Rows with fewer
    than k non-zero weights are padded with weight 0 on their dominant bone."""
    W = np.asarray(W)
    k_eff = min(k, W.shape[1])
    part = np.argpartition(-W, k_eff - 1, axis=1)[:, :k_eff]
    vals = np.take_along_axis(W, part, 1)
    order = np.argsort(-vals, axis=1, kind="stable")
    idx = np.take_along_axis(part, order, 1)
    vals = np.take_along_axis(vals, order, 1)
    if k_eff < k:
        idx = np.concatenate([idx, np.repeat(idx[:, :1], k - k_eff, 1)], 1)
        vals = np.concatenate([vals, np.zeros((len(W), k - k_eff))], 1)
    idx = np.where(vals > 0, idx, idx[:, :1])
    vals = vals / vals.sum(1, keepdims=True)
    return idx.astype(np.int32), vals.astype(np.float32)

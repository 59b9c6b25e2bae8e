"""Accessories: separate pieces of a character get the weights the piece's role calls for.

Heat diffusion (Baran & Popović 2007) is solved per connected piece, so a rigid piece — a hat, a
hair strand, a backpack, a shoulder pad — gets a weight field of its own that splits it between
the bones it spans: in a pose it bends or tears into strips although the artist keeps it rigid.
What an artist does, done automatically (the roles are decided from geometry alone):

* **body**: a piece that *encloses* a bone (rays from a point of the bone, perpendicular to it,
  hit the piece in nearly every direction) and has no other enclosing piece between it and the
  bone: it keeps its heat weights;
* **layer** (sleeves, trousers, a robe, a hat over the head): encloses a bone but lies outside
  another enclosing piece — it takes its weights from the body beneath, by transfer from the
  nearest body vertex (the "nearest surface" weight transfer of Blender's Data Transfer
  modifier), so cloth and skin move together;
* **rigid** (encloses no bone): moves rigidly with one bone — the bone that dominates the body
  surface under it (the area-weighted mean of the transferred weights), weight 1 — unless no
  bone carries half of that surface (a strap or scarf across several bones): then it follows
  the body like a layer.

Rays are cast with :class:`~nodes.skin.visibility.MeshOccluder`.
"""

from __future__ import annotations

import numpy as np

from .visibility import MeshOccluder

__all__ = ["piece_roles", "accessory_weights"]

DIRECTIONS = 12          # rays around a bone point
ENCLOSED = 10            # ... of which must hit the piece for the point to be enclosed
SAMPLES = 7              # points along each bone


def _bone_rays(heads, tails, reach):
    """Rays (starts, ends) perpendicular to every bone at SAMPLES points, DIRECTIONS each."""
    t = (np.arange(SAMPLES) + 0.5) / SAMPLES
    ang = 2 * np.pi * np.arange(DIRECTIONS) / DIRECTIONS
    starts, ends = [], []
    for h, tl in zip(heads, tails):
        axis = tl - h
        L = np.linalg.norm(axis)
        axis = axis / L if L > 0 else np.array([0.0, 1.0, 0.0])
        a = np.cross(axis, [1.0, 0, 0] if abs(axis[0]) < 0.9 else [0, 1.0, 0])
        a /= np.linalg.norm(a)
        b = np.cross(axis, a)
        dirs = np.cos(ang)[:, None] * a + np.sin(ang)[:, None] * b                      # (D,3)
        pts = np.repeat(h + t[:, None] * (tl - h), DIRECTIONS, axis=0)
        starts.append(pts)
        ends.append(pts + reach * np.tile(dirs, (SAMPLES, 1)))
    return np.concatenate(starts), np.concatenate(ends)


def _enclosing(Vp, Fp, rays):
    """How many bone sample points the piece encloses (in nearly every direction around)."""
    hit = ~MeshOccluder(Vp, Fp).segments_clear(*rays, end_tol=0.0)
    return int((hit.reshape(-1, DIRECTIONS).sum(1) >= ENCLOSED).sum())


def piece_roles(V, F, comp, n_comp, heads, tails, bone_point=None):
    """Role per piece (``"body" | "layer" | "rigid"``), pieces labelled by ``comp`` (per vertex)."""
    V = np.asarray(V, float)
    face_comp = comp[F[:, 0]]
    height = float(np.linalg.norm(V.max(0) - V.min(0))) or 1.0
    reach = height              # any distance within the character
    roles = np.array(["rigid"] * n_comp, dtype=object)
    encl = np.zeros(n_comp, dtype=bool)
    rays = _bone_rays(np.asarray(heads, float), np.asarray(tails, float), reach)
    for c in range(n_comp):
        fm = face_comp == c
        if fm.sum() < 4:
            continue
        encl[c] = _enclosing(V, F[fm], rays) > 0
    if not encl.any():                  # nothing encloses a bone (a flat or odd mesh): no roles
        roles[:] = "body"
        return roles
    inner = np.flatnonzero(encl)
    # a layer: most of its vertices are hidden from their nearest bone by another enclosing piece
    for c in inner:
        others = np.isin(face_comp, inner[inner != c])
        if not others.any():
            roles[c] = "body"
            continue
        occ = MeshOccluder(V, F[others])
        vs = np.flatnonzero(comp == c)
        vs = vs[:: max(1, len(vs) // 400)]
        nearest = _nearest_bone_points(V[vs], heads, tails)
        covered = ~occ.segments_clear(nearest, V[vs], end_tol=1e-3)
        roles[c] = "layer" if covered.mean() > 0.6 else "body"
    return roles


def _nearest_bone_points(P, heads, tails):
    best = np.full(len(P), np.inf)
    out = np.zeros_like(P)
    for h, tl in zip(heads, tails):
        d = tl - h
        L2 = float(d @ d) or 1.0
        t = np.clip(((P - h) @ d) / L2, 0, 1)
        q = h + t[:, None] * d
        dist = np.linalg.norm(P - q, axis=1)
        m = dist < best
        best[m], out[m] = dist[m], q[m]
    return out


RIGID_SHARE = 0.5    # a rigid piece's bone must carry at least this share of the body under it
SMOOTHING = 20    # Laplacian smoothing passes over a layer's transferred weights


def _smooth_on_piece(Wp, vs, F):
    """Nearest-vertex transfer jumps where the nearest body point jumps (across a concavity: the
    jaw above the neck); uniform Laplacian smoothing over the piece's own edges removes the
    jumps that would stretch it, keeping the weights' large-scale shape (Blender smooths its
    transferred and heat weights the same way)."""
    import scipy.sparse as sp
    local = np.full(int(F.max()) + 1, -1)
    local[vs] = np.arange(len(vs))
    f = local[F]
    f = f[(f >= 0).all(1)]
    if len(f) == 0:
        return Wp
    i = np.concatenate([f[:, 0], f[:, 1], f[:, 2]])
    j = np.concatenate([f[:, 1], f[:, 2], f[:, 0]])
    A = sp.coo_matrix((np.ones(len(i)), (i, j)), shape=(len(vs), len(vs))).tocsr()
    A = ((A + A.T) > 0).astype(float)
    deg = np.asarray(A.sum(1)).ravel()
    step = sp.diags(1.0 / np.maximum(deg, 1)) @ A
    out = Wp.copy()
    for _ in range(SMOOTHING):
        out = np.where(deg[:, None] > 0, 0.5 * out + 0.5 * (step @ out), out)
    return out / np.maximum(out.sum(1, keepdims=True), 1e-12)


def accessory_weights(V, F, W, comp, n_comp, heads, tails, roles=None):
    """Weights (V,B) with layers transferred from the body and rigid pieces on one bone.
    ``W`` are the heat weights of the same (welded) mesh; ``comp`` labels its pieces."""
    if n_comp <= 1:
        return W
    if roles is None:
        roles = piece_roles(V, F, comp, n_comp, heads, tails)
    body = np.isin(comp, np.flatnonzero(roles == "body"))
    in_face = np.zeros(len(V), dtype=bool)
    in_face[F.ravel()] = True
    body &= in_face
    if not body.any() or body.all():
        return W
    from scipy.spatial import cKDTree
    tree = cKDTree(V[body])
    body_ids = np.flatnonzero(body)
    W = W.copy()
    area = np.zeros(len(V))
    P = V[F]
    fa = 0.5 * np.linalg.norm(np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]), axis=1)
    np.add.at(area, F.ravel(), np.repeat(fa / 3, 3))
    for c in np.flatnonzero(roles != "body"):
        vs = np.flatnonzero((comp == c) & in_face)
        if len(vs) == 0:
            continue
        _, k = tree.query(V[vs])
        transferred = W[body_ids[k]]
        if roles[c] == "layer":
            W[vs] = _smooth_on_piece(transferred, vs, F)
        else:
            mean = (transferred * area[vs, None]).sum(0)
            mean /= max(mean.sum(), 1e-300)
            if mean.max() >= RIGID_SHARE:
                W[vs] = 0.0
                W[vs, int(np.argmax(mean))] = 1.0
            else:           # a long piece across several bones (a strap, a scarf): it follows them
                W[vs] = _smooth_on_piece(transferred, vs, F)
    return W

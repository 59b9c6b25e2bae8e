"""Per-frame fit of the capsule body to the depth points: articulated ICP with free-space terms.

Implements the model-fitting step of Ganapathi et al. ECCV 2012 ("Real-time human pose tracking
from range data": point-to-model ICP plus a free-space constraint) with the silhouette and prior
terms of Wei, Zhang & Chai SIGGRAPH Asia 2012, in a joint-position parametrisation: the unknowns
are the 15 joint positions; bones and the torso's shape are kept by stiff distance residuals
(a ball-jointed articulated body), and limb flexion is limited by keeping each wrist/ankle at least
a minimum distance from its shoulder/hip (elbows and knees cannot fold flat). Each Gauss–Newton
(Levenberg–Marquardt) iteration:

* data: each point ``p`` is matched to its nearest capsule; residual ``|p - q| - r`` (``q`` the
  closest axis point), robust Geman–McClure weight;
* silhouette (free space across the image): capsule axis samples that project outside the person
  mask are pulled laterally to the nearest mask pixel (distance transform);
* free space along the ray: samples whose front surface lies more than a margin in front of the
  observed depth are pushed back;
* motion prior: a weak pull towards the constant-velocity prediction.

The 45×45 normal equations are accumulated point by point in a numba kernel (the probe in the
issue measured 5–12 ms per iteration of Python overhead for the numpy version; this is ~0.2 ms).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from scipy import ndimage

from nodes.tracker.body_model import BodyModel
from nodes.tracker.segmentation import Segment

AXIS_SAMPLES = 5


@dataclass
class FitConfig:
    iterations: int = 8
    robust_scale: float = 0.05          # m, Geman–McClure scale of the data term
    max_residual: float = 0.25          # m, points further from the model are ignored
    w_data: float = 1.0
    w_length: float = 30.0
    w_silhouette: float = 0.6
    w_free_space: float = 0.6
    w_prior: float = 0.02
    free_space_margin: float = 0.04     # m
    min_limb_fold: float = 0.45         # end–root distance ≥ this share of the limb's length
    damping: float = 1e-4
    w_collision: float = 0.0         # off: side capsules start at the shoulders (arms at rest collide)
    max_step: float = 0.10              # m, trust region per iteration and joint


@dataclass
class FitResult:
    joints: np.ndarray          # (15, 3)
    explained: float            # share of points within 4 cm of the model surface
    outside: float              # share of in-image axis samples outside the silhouette
    support: np.ndarray         # (15,) points near each joint's capsules (for confidence)
    mean_residual: float


class SilhouetteField:
    """Per-frame lookup table of the mask: the nearest mask pixel of every pixel."""

    def __init__(self, seg: Segment):
        self.seg = seg
        self.h, self.w = seg.mask.shape
        _, idx = ndimage.distance_transform_edt(~seg.mask, return_indices=True)
        self.near_v = np.ascontiguousarray(idx[0], dtype=np.int32)
        self.near_u = np.ascontiguousarray(idx[1], dtype=np.int32)


def _project(X: np.ndarray, k) -> tuple[np.ndarray, np.ndarray]:
    z = np.maximum(X[..., 2], 0.1)
    return k.cx - k.fx * X[..., 0] / z, k.cy - k.fy * X[..., 1] / z


@numba.njit(cache=True, fastmath=True)
def _nearest_capsule(px, py, pz, X, cap_a, cap_b, radius):
    best, best_s, best_t = 1e9, -1, 0.0
    bnx, bny, bnz = 0.0, 0.0, 0.0
    for s in range(cap_a.shape[0]):
        ax, ay, az = X[cap_a[s], 0], X[cap_a[s], 1], X[cap_a[s], 2]
        dx, dy, dz = X[cap_b[s], 0] - ax, X[cap_b[s], 1] - ay, X[cap_b[s], 2] - az
        l2 = dx * dx + dy * dy + dz * dz
        t = 0.0
        if l2 > 1e-12:
            t = ((px - ax) * dx + (py - ay) * dy + (pz - az) * dz) / l2
            t = min(max(t, 0.0), 1.0)
        qx, qy, qz = px - (ax + t * dx), py - (ay + t * dy), pz - (az + t * dz)
        d = np.sqrt(qx * qx + qy * qy + qz * qz)
        e = d - radius[s]
        if e < best:
            best, best_s, best_t = e, s, t
            inv = 1.0 / max(d, 1e-9)
            bnx, bny, bnz = qx * inv, qy * inv, qz * inv
    return best, best_s, best_t, bnx, bny, bnz


@numba.njit(cache=True, fastmath=True)
def _add_pair(H, g, ia, ib, ca, cb, nx, ny, nz, w, r):
    """Residual r with Jacobian ca·nᵀ on joint ia and cb·nᵀ on joint ib, weight w."""
    n = (nx, ny, nz)
    for i in range(3):
        g[3 * ia + i] += w * ca * n[i] * r
        g[3 * ib + i] += w * cb * n[i] * r
        for j in range(3):
            nn = w * n[i] * n[j]
            H[3 * ia + i, 3 * ia + j] += ca * ca * nn
            H[3 * ia + i, 3 * ib + j] += ca * cb * nn
            H[3 * ib + i, 3 * ia + j] += ca * cb * nn
            H[3 * ib + i, 3 * ib + j] += cb * cb * nn


@numba.njit(cache=True, fastmath=True)
def _fit_kernel(X, P, cap_a, cap_b, radius, mask, free, zimg, near_u, near_v, fx, fy, cx, cy,
                pair_i, pair_j, pair_len, pair_w, chains, chain_len, prior, use_prior,
                coll_limb, coll_torso, coll_t0, w_collision,
                iterations, robust_scale, max_residual, w_data, w_length, w_sil, w_free, w_prior,
                margin, min_fold, damping, max_step):
    n_pts = P.shape[0]
    S = cap_a.shape[0]
    h, w_img = mask.shape
    inv_n = 1.0 / max(n_pts, 1)
    n_samples = S * AXIS_SAMPLES
    for it in range(iterations):
        H = np.zeros((45, 45))
        g = np.zeros(45)
        # data term
        for p in range(n_pts):
            e, s, t, nx, ny, nz = _nearest_capsule(P[p, 0], P[p, 1], P[p, 2], X, cap_a, cap_b, radius)
            if abs(e) > max_residual:
                continue
            r2 = (e / robust_scale) ** 2
            w = w_data * inv_n / ((1.0 + r2) * (1.0 + r2))
            _add_pair(H, g, cap_a[s], cap_b[s], -(1.0 - t), -t, nx, ny, nz, w, e)
        # silhouette and free space on axis samples
        ws = w_sil / n_samples
        wf = w_free / n_samples
        for s in range(S):
            ia, ib = cap_a[s], cap_b[s]
            for k in range(AXIS_SAMPLES):
                t = k / (AXIS_SAMPLES - 1.0)
                sx = X[ia, 0] + t * (X[ib, 0] - X[ia, 0])
                sy = X[ia, 1] + t * (X[ib, 1] - X[ia, 1])
                sz = X[ia, 2] + t * (X[ib, 2] - X[ia, 2])
                zz = max(sz, 0.1)
                u = int(np.floor(cx - fx * sx / zz + 0.5))
                v = int(np.floor(cy - fy * sy / zz + 0.5))
                if u < 0 or u >= w_img or v < 0 or v >= h:
                    continue
                if free[v, u]:
                    tx = -(near_u[v, u] - cx) * zz / fx
                    ty = -(near_v[v, u] - cy) * zz / fy
                    _add_pair(H, g, ia, ib, 1.0 - t, t, 1.0, 0.0, 0.0, ws, sx - tx)
                    _add_pair(H, g, ia, ib, 1.0 - t, t, 0.0, 1.0, 0.0, ws, sy - ty)
                else:
                    zo = zimg[v, u]
                    front = sz - radius[s]
                    if zo > 0 and front < zo - margin:
                        _add_pair(H, g, ia, ib, 1.0 - t, t, 0.0, 0.0, 1.0, wf, front - (zo - margin))
        # self-collision: limb capsule samples are kept out of the torso's capsules
        for q in range(coll_limb.shape[0]):
            c, tc = coll_limb[q], coll_torso[q]
            ia, ib = cap_a[c], cap_b[c]
            for k in range(AXIS_SAMPLES):
                t = coll_t0[q] + (1.0 - coll_t0[q]) * k / (AXIS_SAMPLES - 1.0)
                sx = X[ia, 0] + t * (X[ib, 0] - X[ia, 0])
                sy = X[ia, 1] + t * (X[ib, 1] - X[ia, 1])
                sz = X[ia, 2] + t * (X[ib, 2] - X[ia, 2])
                one = np.empty(1, np.int64)
                e, s_, t_, nx, ny, nz = _nearest_capsule(sx, sy, sz, X, cap_a[tc:tc + 1], cap_b[tc:tc + 1],
                                                         radius[tc:tc + 1])
                lim = radius[c] * 0.8
                if e < lim:
                    _add_pair(H, g, ia, ib, 1.0 - t, t, nx, ny, nz, w_collision / AXIS_SAMPLES, e - lim)
        # distance constraints: bones, torso shape
        for q in range(pair_i.shape[0]):
            i, j = pair_i[q], pair_j[q]
            dx, dy, dz = X[i, 0] - X[j, 0], X[i, 1] - X[j, 1], X[i, 2] - X[j, 2]
            ln = max(np.sqrt(dx * dx + dy * dy + dz * dz), 1e-9)
            _add_pair(H, g, i, j, 1.0, -1.0, dx / ln, dy / ln, dz / ln, w_length * pair_w[q], ln - pair_len[q])
        # limb folding limit (one-sided)
        for c in range(chains.shape[0]):
            i, j = chains[c, 2], chains[c, 0]
            dx, dy, dz = X[i, 0] - X[j, 0], X[i, 1] - X[j, 1], X[i, 2] - X[j, 2]
            ln = max(np.sqrt(dx * dx + dy * dy + dz * dz), 1e-9)
            lim = min_fold * chain_len[c]
            if ln < lim:
                _add_pair(H, g, i, j, 1.0, -1.0, dx / ln, dy / ln, dz / ln, w_length, ln - lim)
        for i in range(45):
            H[i, i] += damping
            if use_prior:
                H[i, i] += w_prior
                g[i] += w_prior * (X.ravel()[i] - prior.ravel()[i])
        step = np.linalg.solve(H, -g)
        mx = 0.0
        for j in range(15):
            m = np.sqrt(step[3 * j] ** 2 + step[3 * j + 1] ** 2 + step[3 * j + 2] ** 2)
            mx = max(mx, m)
        scale = 1.0 if mx <= max_step else max_step / mx
        for j in range(15):
            for i in range(3):
                X[j, i] += scale * step[3 * j + i]
        if mx < 1e-4:
            break
    return X


@numba.njit(cache=True, fastmath=True)
def _residuals_kernel(X, P, cap_a, cap_b, radius):
    n = P.shape[0]
    e = np.empty(n)
    s_out = np.empty(n, np.int64)
    for p in range(n):
        ee, s, t, nx, ny, nz = _nearest_capsule(P[p, 0], P[p, 1], P[p, 2], X, cap_a, cap_b, radius)
        e[p] = ee
        s_out[p] = s
    return e, s_out


def model_residuals(X: np.ndarray, points: np.ndarray, body: BodyModel):
    """Signed distance of every point to the nearest capsule surface, and that capsule."""
    return _residuals_kernel(np.ascontiguousarray(X, dtype=np.float64), np.ascontiguousarray(points, dtype=np.float64),
                             body.cap_a, body.cap_b, body.radius)


def _chains(body: BodyModel):
    ch = np.array(body.limb_chains, dtype=np.int64).reshape(-1, 3)
    ln = np.array([np.linalg.norm(body.rest[a] - body.rest[b]) + np.linalg.norm(body.rest[b] - body.rest[c])
                   for a, b, c in ch])
    return ch, ln


def fit(X0: np.ndarray, seg: Segment, body: BodyModel, prior: np.ndarray | None,
        cfg: FitConfig = FitConfig(), field: SilhouetteField | None = None,
        iterations: int | None = None) -> FitResult:
    """Fit the body to ``seg`` starting at ``X0`` (15×3); ``prior`` = predicted joints or None."""
    X = np.array(X0, dtype=np.float64)
    P = np.ascontiguousarray(seg.points, dtype=np.float64)
    field = field or SilhouetteField(seg)
    k = seg.intrinsics
    chains, chain_len = _chains(body)
    pr = np.asarray(prior if prior is not None else X, dtype=np.float64)
    X = _fit_kernel(X, P, body.cap_a, body.cap_b, body.radius, seg.mask, seg.free, seg.z.astype(np.float64, copy=False),
                    field.near_u, field.near_v, k.fx, k.fy, k.cx, k.cy,
                    body.pair_i, body.pair_j, body.pair_len, body.pair_w, chains, chain_len, pr, prior is not None,
                    body.coll_limb, body.coll_torso, body.coll_t0, cfg.w_collision,
                    cfg.iterations if iterations is None else iterations, cfg.robust_scale, cfg.max_residual,
                    cfg.w_data, cfg.w_length, cfg.w_silhouette, cfg.w_free_space, cfg.w_prior,
                    cfg.free_space_margin, cfg.min_limb_fold, cfg.damping, cfg.max_step)
    e, s = model_residuals(X, P, body)
    near = np.abs(e) < 0.04
    support = np.zeros(15)
    np.add.at(support, body.cap_a[s[near]], 0.5)
    np.add.at(support, body.cap_b[s[near]], 0.5)
    A, B = X[body.cap_a], X[body.cap_b]
    ts = np.linspace(0.0, 1.0, AXIS_SAMPLES)
    Xs = A[:, None, :] + ts[None, :, None] * (B - A)[:, None, :]
    u, v = _project(Xs, k)
    ui = np.round(u).astype(int)
    vi = np.round(v).astype(int)
    inb = (ui >= 0) & (ui < field.w) & (vi >= 0) & (vi < field.h)
    off = np.zeros_like(inb)
    off[inb] = seg.free[vi[inb], ui[inb]]
    # off the image is not evidence against the model (a body cut by the frame edge)
    outside = float(off.sum() / max(inb.sum(), 1))
    return FitResult(X, float(near.mean()) if len(P) else 0.0, outside, support,
                     float(np.mean(np.abs(e))) if len(P) else np.inf)

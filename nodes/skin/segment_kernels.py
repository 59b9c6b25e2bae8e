"""numba kernels of :mod:`nodes.skin.visibility`: Amanatides & Woo's grid walk (1987) with
Möller & Trumbore's ray–triangle test (1997). Imported only when weights are really computed
(numba costs ~0.5 s to import); compiled once and cached next to this file."""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def hit_triangle(o, d, tfar, V, F, t):
    a, b, c = F[t, 0], F[t, 1], F[t, 2]
    e1x, e1y, e1z = V[b, 0] - V[a, 0], V[b, 1] - V[a, 1], V[b, 2] - V[a, 2]
    e2x, e2y, e2z = V[c, 0] - V[a, 0], V[c, 1] - V[a, 1], V[c, 2] - V[a, 2]
    px, py, pz = d[1] * e2z - d[2] * e2y, d[2] * e2x - d[0] * e2z, d[0] * e2y - d[1] * e2x
    det = e1x * px + e1y * py + e1z * pz
    if abs(det) < 1e-20:
        return False
    inv = 1.0 / det
    sx, sy, sz = o[0] - V[a, 0], o[1] - V[a, 1], o[2] - V[a, 2]
    u = (sx * px + sy * py + sz * pz) * inv
    if u < 0.0 or u > 1.0:
        return False
    qx, qy, qz = sy * e1z - sz * e1y, sz * e1x - sx * e1z, sx * e1y - sy * e1x
    v = (d[0] * qx + d[1] * qy + d[2] * qz) * inv
    if v < 0.0 or u + v > 1.0:
        return False
    tt = (e2x * qx + e2y * qy + e2z * qz) * inv
    return 0.0 <= tt <= tfar

@numba.njit(cache=True, nogil=True)
def blocked(starts, ends, tfar, V, F, lo, cell, dims, cell_start, cell_tris):
    n = starts.shape[0]
    out = np.zeros(n, dtype=np.bool_)
    o = np.empty(3)
    d = np.empty(3)
    for i in range(n):
        zero = True
        for k in range(3):
            o[k] = starts[i, k]
            d[k] = ends[i, k] - starts[i, k]
            if d[k] != 0.0:
                zero = False
        if zero:
            continue
        # cell of the start and DDA set-up
        ijk = np.empty(3, dtype=np.int64)
        step = np.empty(3, dtype=np.int64)
        tmax = np.empty(3)
        tdelta = np.empty(3)
        for k in range(3):
            c = int(np.floor((o[k] - lo[k]) / cell))
            ijk[k] = min(max(c, 0), dims[k] - 1)
            if d[k] > 0:
                step[k] = 1
                tmax[k] = (lo[k] + (ijk[k] + 1) * cell - o[k]) / d[k]
                tdelta[k] = cell / d[k]
            elif d[k] < 0:
                step[k] = -1
                tmax[k] = (lo[k] + ijk[k] * cell - o[k]) / d[k]
                tdelta[k] = -cell / d[k]
            else:
                step[k] = 0
                tmax[k] = np.inf
                tdelta[k] = np.inf
        while True:
            cid = (ijk[0] * dims[1] + ijk[1]) * dims[2] + ijk[2]
            for p in range(cell_start[cid], cell_start[cid + 1]):
                if hit_triangle(o, d, tfar, V, F, cell_tris[p]):
                    out[i] = True
                    break
            if out[i]:
                break
            k = 0
            if tmax[1] < tmax[k]:
                k = 1
            if tmax[2] < tmax[k]:
                k = 2
            if tmax[k] > tfar:
                break
            ijk[k] += step[k]
            if ijk[k] < 0 or ijk[k] >= dims[k]:
                break
            tmax[k] += tdelta[k]
    return out


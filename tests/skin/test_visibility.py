"""The grid segment caster against a brute-force Möller–Trumbore test of every triangle."""

from __future__ import annotations

import numpy as np
import trimesh

from nodes.skin.visibility import MeshOccluder


def brute_blocked(V, F, s, e, tfar):
    out = np.zeros(len(s), bool)
    A, B, C = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    e1, e2 = B - A, C - A
    for i in range(len(s)):
        d = e[i] - s[i]
        p = np.cross(d, e2)
        det = (e1 * p).sum(1)
        ok = np.abs(det) > 1e-20
        inv = np.where(ok, 1 / np.where(ok, det, 1), 0)
        t0 = s[i] - A
        u = (t0 * p).sum(1) * inv
        q = np.cross(t0, e1)
        v = (q * d).sum(1) * inv
        t = (q * e2).sum(1) * inv
        out[i] = np.any(ok & (u >= 0) & (u <= 1) & (v >= 0) & (u + v <= 1) & (t >= 0) & (t <= tfar))
    return out


def test_grid_caster_matches_brute_force():
    rng = np.random.default_rng(3)
    mesh = trimesh.creation.icosphere(subdivisions=3)
    mesh.vertices *= [1.0, 2.0, 0.5]
    V, F = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    s = rng.uniform(-1.5, 1.5, (400, 3)) * [1, 2, 0.5]
    e = rng.uniform(-1.5, 1.5, (400, 3)) * [1, 2, 0.5]
    s[:50] = 0.0                                   # from inside: blocked only if the end is outside
    e[-20:] = s[-20:]                              # zero length: clear
    got = MeshOccluder(V, F).segments_clear(s, e, end_tol=1e-3)
    want = ~brute_blocked(V, F, s, e, 1 - 1e-3)
    want[-20:] = True
    assert (got == want).mean() > 0.995 and got[-20:].all()
    assert 0.2 < got[:-20].mean() < 0.8                # both outcomes are exercised

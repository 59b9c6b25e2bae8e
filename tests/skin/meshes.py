"""Small synthetic meshes for the skinning tests (closed tubes, boxes, spheres, broken variants)."""

from __future__ import annotations

import numpy as np
import trimesh


def tube(radius=0.1, length=2.0, n_around=32, n_along=101, capped=True):
    """A closed cylinder along +z from z = -length/2 to +length/2 (caps are fans to a centre)."""
    a = np.linspace(0, 2 * np.pi, n_around, endpoint=False)
    z = np.linspace(-length / 2, length / 2, n_along)
    ring = np.stack([radius * np.cos(a), radius * np.sin(a)], 1)
    V = np.concatenate([np.column_stack([np.tile(ring, (n_along, 1)), np.repeat(z, n_around)])])
    F = []
    for i in range(n_along - 1):
        for k in range(n_around):
            p, q = i * n_around + k, i * n_around + (k + 1) % n_around
            F += [(p, q, q + n_around), (p, q + n_around, p + n_around)]
    F = np.array(F)
    if capped:
        bottom, top = len(V), len(V) + 1
        V = np.vstack([V, [0, 0, -length / 2], [0, 0, length / 2]])
        last = (n_along - 1) * n_around
        caps = [(bottom, (k + 1) % n_around, k) for k in range(n_around)]
        caps += [(top, last + k, last + (k + 1) % n_around) for k in range(n_around)]
        F = np.vstack([F, caps])
    return V, F


def box(lo, hi, subdivisions=2):
    m = trimesh.creation.box(bounds=np.array([lo, hi], dtype=float))
    for _ in range(subdivisions):
        m = m.subdivide()
    return np.asarray(m.vertices), np.asarray(m.faces)


def sphere(subdivisions=4, radius=1.0):
    m = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    return np.asarray(m.vertices), np.asarray(m.faces)

"""Small batched rotation builders for the retarget (rotation matrices, (N, 3, 3)).

These run every frame on a dozen bones, where building one ``scipy.spatial.transform.Rotation``
per bone would cost more than the whole frame budget; scipy does the one batched matrix →
quaternion conversion at the end. Formulas: the minimal rotation taking unit ``a`` to unit ``b``
is Rodrigues' formula in the form ``R = c·I + [v]× + v vᵀ / (1 + c)`` with ``v = a × b``,
``c = a · b`` (paper §2.1, eq. 1); a frame from a primary and a secondary direction is
Gram–Schmidt.
"""

from __future__ import annotations

import numpy as np

EPS = 1e-9


_ONES = np.ones(3)


def dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise dot products."""
    return (a * b) @ _ONES


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross products ``[a]× b`` (``np.cross`` costs ~10 µs of argument handling)."""
    if a.shape != b.shape:
        a, b = np.broadcast_arrays(a, b)
    return (skew(a) @ b[..., None])[..., 0]


def unit(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows of ``v`` normalised, and their norms (rows of zero length stay zero)."""
    n = np.sqrt((v * v) @ _ONES)
    return v / np.maximum(n, EPS)[..., None], n


# skew(v) = v @ _SKEW reshaped to 3×3 (one product instead of six element assignments).
_SKEW = np.zeros((3, 9))
_SKEW[2, 1], _SKEW[1, 2], _SKEW[2, 3], _SKEW[0, 5], _SKEW[1, 6], _SKEW[0, 7] = -1, 1, 1, -1, -1, 1


def skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrices [v]× of the rows of ``v``."""
    return (v @ _SKEW).reshape(v.shape[:-1] + (3, 3))


def any_perpendicular(a: np.ndarray) -> np.ndarray:
    """A unit vector perpendicular to each unit row of ``a``."""
    helper = np.where(np.abs(a[..., :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    return unit(cross(a, np.broadcast_to(helper, a.shape)))[0]


def min_rotation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N, 3, 3) minimal rotations taking unit rows ``a`` to unit rows ``b``.

    Antiparallel pairs (no unique minimal rotation) turn 180° about a perpendicular axis.
    """
    v = cross(a, b)
    c = dot(a, b)
    denom = 1.0 + c
    safe = denom > 1e-8
    vv = v[..., :, None] * v[..., None, :]
    R = c[..., None, None] * np.eye(3) + skew(v) + vv / np.where(safe, denom, 1.0)[..., None, None]
    if not safe.all():
        p = any_perpendicular(a[~safe])
        R[~safe] = 2.0 * p[..., :, None] * p[..., None, :] - np.eye(3)
    return R


def rotate_min(a: np.ndarray, b: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rows of ``v`` turned by the minimal rotations taking unit ``a`` to unit ``b`` (the same as
    ``min_rotation(a, b) @ v`` without building the matrices; a ≈ -b turns about a perpendicular)."""
    w = cross(a, b)
    c = dot(a, b)
    denom = 1.0 + c
    if (denom > 1e-8).all():
        return c[..., None] * v + cross(w, v) + w * (dot(w, v) / denom)[..., None]
    return (min_rotation(a, b) @ v[..., None])[..., 0]


def frame(primary: np.ndarray, secondary: np.ndarray, primary_is_unit: bool = False
          ) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3, 3) orthonormal frames with columns (p̂, ŝ⊥, p̂ × ŝ⊥), and a (N,) mask of rows whose
    secondary was (nearly) parallel to the primary (their ŝ⊥ is an arbitrary perpendicular)."""
    e1 = primary if primary_is_unit else unit(primary)[0]
    s = secondary - dot(secondary, e1)[..., None] * e1
    e2, n = unit(s)
    bad = n < 1e-6
    if bad.any():
        e2[bad] = any_perpendicular(e1[bad])
    out = np.empty(e1.shape + (3,))
    out[..., 0], out[..., 1], out[..., 2] = e1, e2, cross(e1, e2)
    return out, bad


def axis_angle(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotations by ``angle`` (radians) about unit ``axis`` rows (Rodrigues)."""
    K = skew(axis)
    s, c = np.sin(angle)[..., None, None], np.cos(angle)[..., None, None]
    return np.eye(3) + s * K + (1.0 - c) * (K @ K)



"""Rotations smoothed as rotations: a local chart (rotation vectors around a per-joint anchor).

Linear filters need a vector space. For each joint we keep an anchor rotation ``a`` and represent
a rotation ``q`` by ``v = log(a⁻¹ q)`` (a rotation vector, radians). A rotation at constant angular
velocity through the anchor, ``q(t) = a exp(ω t)``, is exactly linear in this chart, so the
fixed-lag smoother's exactness for straight lines carries over to uniform rotation. The log takes
the hemisphere ``w ≥ 0`` of ``a⁻¹ q``, so the chart ignores the q / −q sign ambiguity, and anchors are
moved to the latest sample (:meth:`LocalChart.reanchor`) before the chart's distortion grows: no
Euler angles, no wrap.

The per-frame path is hand-vectorised numpy on (J, 4) arrays because scipy's ``Rotation`` costs
15–50 µs per call here and a frame needs six such calls; the helpers are tested against scipy.
Quaternions are w, x, y, z.
"""

from __future__ import annotations

import numpy as np


# L(q)[i, j] = SIGN[i, j] · q[INDEX[i, j]]: the Hamilton product as a matrix, gathered in one step
_INDEX = np.array([[0, 1, 2, 3], [1, 0, 3, 2], [2, 3, 0, 1], [3, 2, 1, 0]])
_SIGN = np.array([[1.0, -1, -1, -1], [1, 1, -1, 1], [1, 1, 1, -1], [1, -1, 1, 1]])


def left_matrix(q: np.ndarray) -> np.ndarray:
    """(…, 4, 4) matrices L with ``L(q) @ p == q ⊗ p`` (Hamilton product, w-x-y-z)."""
    return np.asarray(q, dtype=float)[..., _INDEX] * _SIGN


def conjugate(q: np.ndarray) -> np.ndarray:
    return np.asarray(q, dtype=float) * np.array([1.0, -1.0, -1.0, -1.0])


def multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a ⊗ b`` of broadcastable quaternion arrays."""
    return np.einsum("...ij,...j->...i", left_matrix(a), np.asarray(b, dtype=float))


def log(q: np.ndarray) -> np.ndarray:
    """Rotation vectors (…, 3) of unit quaternions (…, 4); q and −q give the same vector."""
    q = np.asarray(q, dtype=float)
    v = q[..., 1:]
    s = np.sqrt(np.einsum("...i,...i->...", v, v))
    angle = 2.0 * np.arctan2(s, q[..., 0])            # in [0, 2π]
    angle[angle > np.pi] -= 2.0 * np.pi               # the other hemisphere: −q, same rotation
    # angle / s → ±2 as s → 0 (sign of w); s < 1e-8 is an angle below 2e-8 rad
    scale = np.divide(angle, s, out=np.where(q[..., 0] < 0, -2.0, 2.0), where=s > 1e-8)
    return v * scale[..., None]


def exp(v: np.ndarray) -> np.ndarray:
    """Unit quaternions (…, 4) of rotation vectors (…, 3)."""
    v = np.asarray(v, dtype=float)
    angle = np.sqrt(np.einsum("...i,...i->...", v, v))
    out = np.empty(v.shape[:-1] + (4,))
    out[..., 0] = np.cos(0.5 * angle)
    scale = np.divide(np.sin(0.5 * angle), angle, out=np.full_like(angle, 0.5), where=angle > 1e-8)
    np.multiply(v, scale[..., None], out=out[..., 1:])
    return out


def sign_continuous(q: np.ndarray) -> np.ndarray:
    """Flip signs along axis 0 (time) so that consecutive quaternions have a non-negative dot product."""
    q = np.array(q, dtype=float)
    if len(q) < 2:
        return q
    flips = np.einsum("t...i,t...i->t...", q[1:], q[:-1]) < 0
    sign = np.where(np.cumsum(flips, axis=0) % 2 == 1, -1.0, 1.0)
    q[1:] *= sign[..., None]
    return q



class LocalChart:
    """Per-joint anchors and the maps between unit quaternions (J, 4) and chart vectors (J, 3)."""

    def __init__(self, anchors: np.ndarray):
        self.set_anchors(np.asarray(anchors, dtype=float), np.ones(len(anchors), dtype=bool))

    def set_anchors(self, anchors: np.ndarray, which: np.ndarray) -> None:
        if not hasattr(self, "anchors"):
            self.anchors = np.array(anchors, dtype=float)
            self._to = left_matrix(conjugate(self.anchors))
            self._from = left_matrix(self.anchors)
        else:
            self.anchors[which] = anchors[which]
            self._to[which] = left_matrix(conjugate(anchors[which]))
            self._from[which] = left_matrix(anchors[which])

    def to_chart(self, q: np.ndarray) -> np.ndarray:
        return log(np.einsum("jab,jb->ja", self._to, q))

    def from_chart(self, v: np.ndarray) -> np.ndarray:
        return np.einsum("jab,jb->ja", self._from, exp(v))

    def reanchor(self, which: np.ndarray, new_anchors: np.ndarray, *histories: np.ndarray) -> None:
        """Move the anchors of joints ``which`` to ``new_anchors`` (J, 4), re-expressing each of
        ``histories`` (…, J, 3) — chart vectors in the old chart — in place."""
        idx = np.flatnonzero(which)
        if idx.size == 0:
            return
        old = self.anchors[idx]
        # v_new = log(b⁻¹ a exp(v_old)) for old anchor a and new anchor b
        change = left_matrix(multiply(conjugate(new_anchors[idx]), old))
        for history in histories:
            history[..., idx, :] = log(np.einsum("jab,...jb->...ja", change, exp(history[..., idx, :])))
        self.set_anchors(new_anchors, which)

"""Forward kinematics of a rig from a Pose — the one implementation shared by skin, viewer and tests.

Conventions (the contract of ``messages.Pose`` for every rig in ``rigs/``):

* A rig's joints are listed parents-first; ``parents[j]`` is the parent index, -1 for the root.
* ``rest_positions[j]`` is joint ``j``'s *global* rest position (its head), metres, character
  frame. In the rest pose every joint frame is aligned with the character frame (rest global
  rotation = identity), so the inverse bind matrix of joint ``j`` is a pure translation by
  ``-rest_positions[j]``.
* ``rotations[j]`` is joint ``j``'s **local** rotation relative to the rest pose, a unit quaternion
  in **w, x, y, z** order: the identity quaternion everywhere is the rest pose. The global
  rotation is ``G_j = G_parent(j) · R(q_j)`` (``G_root = R(q_root)``).
* ``root_translation`` moves the root away from its rest position: the root's global position is
  ``rest_positions[root] + root_translation``; a child sits at
  ``p_j = p_parent + G_parent · (rest_j - rest_parent)``.
* Skinning matrices are ``global_j · inverse_bind_j``, i.e. ``[G_j | p_j - G_j · rest_j]``: they map
  a rest-pose vertex to its posed position (linear blend skinning).

Everything is vectorised over an optional leading batch axis (frames). Rotations compose level by
level (joints of equal depth together); positions are one product with a path matrix
(:func:`joint_positions`, usable on its own when global rotations are already known). Functions:
:func:`global_transforms` (4×4), :func:`skinning_matrices` (3×4, for LBS),
:func:`global_rotations_positions`, :func:`joint_positions`, :func:`inverse_bind_matrices`,
:func:`quaternions_to_matrices` / :func:`matrices_to_quaternions`.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np


@lru_cache(maxsize=64)
def _levels(parents: tuple[int, ...]) -> tuple[np.ndarray, ...]:
    """Joint indices grouped by depth (root level first); parents precede children."""
    depth = np.zeros(len(parents), dtype=np.int64)
    for j, p in enumerate(parents):
        if p >= j:
            raise ValueError(f"joint {j}: parent {p} must come before it")
        depth[j] = 0 if p < 0 else depth[p] + 1
    return tuple(np.flatnonzero(depth == d) for d in range(int(depth.max()) + 1))


@lru_cache(maxsize=64)
def _path_matrix(parents: tuple[int, ...]) -> np.ndarray:
    """(J, J) A[j, k] = 1 when joint k is j itself or one of its ancestors, the root excepted:
    then ``p_j = p_root + Σ_k A[j, k] · (G_parent(k) · offset_k)``."""
    n = len(parents)
    A = np.zeros((n, n))
    for j in range(n):
        k = j
        while k >= 0 and parents[k] >= 0:
            A[j, k] = 1.0
            k = parents[k]
    return A


class Kinematics:
    """A rig's tree, prepared once: parents, bone offsets, tree levels, path matrix. The module's
    functions build (and cache) one per rig; hot loops may hold one and call its methods."""

    def __init__(self, parents, rest_positions):
        self.parents = tuple(int(p) for p in parents)
        self.rest = np.array(rest_positions, dtype=np.float64)
        n = len(self.parents)
        if self.rest.shape != (n, 3):
            raise ValueError(f"expected {n} rest positions, got {self.rest.shape}")
        self.parent_arr = np.asarray(self.parents)
        self.safe = np.maximum(self.parent_arr, 0)
        self.offsets = (self.rest - self.rest[self.safe])[:, :, None]
        self.base = self.rest[int(np.flatnonzero(self.parent_arr < 0)[0])]
        self.path = _path_matrix(self.parents)
        self.levels = [(lv, self.parent_arr[lv]) for lv in _levels(self.parents)]

    def positions(self, global_rotations: np.ndarray, root_translation=None) -> np.ndarray:
        """(..., J, 3) joint positions from (..., J, 3, 3) *global* rotations: each bone's rest
        offset turned by its parent's rotation, summed along the path from the root (one matrix
        product; no loop over the tree)."""
        rel = (global_rotations[..., self.safe, :, :] @ self.offsets)[..., 0]      # (..., J, 3)
        pos = self.base + self.path @ rel
        if root_translation is not None:
            pos = pos + np.asarray(root_translation, dtype=np.float64)[..., None, :]
        return pos

    def global_rotations(self, local: np.ndarray) -> np.ndarray:
        """(..., J, 3, 3) global rotations from local ones, composed level by level."""
        g_rot = np.empty(local.shape)
        for level, par in self.levels:
            if par[0] < 0:                                        # the root level
                g_rot[..., level, :, :] = local[..., level, :, :]
            else:
                g_rot[..., level, :, :] = g_rot[..., par, :, :] @ local[..., level, :, :]
        return g_rot


_KINEMATICS: dict = {}


def kinematics(parents, rest_positions) -> Kinematics:
    """The (cached) :class:`Kinematics` of a rig."""
    parents_a = np.asarray(parents)
    rest = np.asarray(rest_positions, dtype=np.float64)
    key = (parents_a.tobytes(), parents_a.dtype.str, rest.tobytes())
    kin = _KINEMATICS.get(key)
    if kin is None:
        if len(_KINEMATICS) > 64:
            _KINEMATICS.clear()
        kin = _KINEMATICS[key] = Kinematics(parents_a.tolist(), rest)
    return kin


def joint_positions(parents, rest_positions, global_rotations: np.ndarray, root_translation=None) -> np.ndarray:
    """(..., J, 3) joint positions from (..., J, 3, 3) *global* rotations (see
    :meth:`Kinematics.positions`)."""
    return kinematics(parents, rest_positions).positions(global_rotations, root_translation)


def matrices_to_quaternions(R: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices -> (..., 4) unit quaternions w, x, y, z (Shepperd's method:
    each row of the symmetric matrix K is proportional to q; take the best-conditioned row).
    Same result as scipy's ``Rotation.from_matrix(R).as_quat(scalar_first=True)`` up to sign,
    without its per-call overhead (it is called once per frame in the retarget)."""
    m = np.asarray(R, dtype=np.float64)
    K = (m.reshape(m.shape[:-2] + (9,)) @ _K_FROM_M + _K_CONST).reshape(m.shape[:-2] + (4, 4))
    flat = K.reshape(-1, 4, 4)
    best = np.argmax(flat.reshape(-1, 16)[:, ::5], axis=-1)
    q = flat[np.arange(len(flat)), best].reshape(m.shape[:-2] + (4,))
    q /= np.sqrt((q * q) @ np.ones(4))[..., None]
    return q * np.where(q[..., :1] < 0, -1.0, 1.0)


def _k_map() -> tuple[np.ndarray, np.ndarray]:
    """K (4×4, rows ∝ q) as a linear function of the 9 matrix entries plus a constant."""
    W = np.zeros((9, 16))
    c = np.zeros(16)
    e = {(i, j): 3 * i + j for i in range(3) for j in range(3)}
    rows = [
        [{(0, 0): 1, (1, 1): 1, (2, 2): 1}, {(2, 1): 1, (1, 2): -1}, {(0, 2): 1, (2, 0): -1}, {(1, 0): 1, (0, 1): -1}],
        [{(2, 1): 1, (1, 2): -1}, {(0, 0): 1, (1, 1): -1, (2, 2): -1}, {(0, 1): 1, (1, 0): 1}, {(0, 2): 1, (2, 0): 1}],
        [{(0, 2): 1, (2, 0): -1}, {(0, 1): 1, (1, 0): 1}, {(0, 0): -1, (1, 1): 1, (2, 2): -1}, {(1, 2): 1, (2, 1): 1}],
        [{(1, 0): 1, (0, 1): -1}, {(0, 2): 1, (2, 0): 1}, {(1, 2): 1, (2, 1): 1}, {(0, 0): -1, (1, 1): -1, (2, 2): 1}],
    ]
    for r, row in enumerate(rows):
        for col, terms in enumerate(row):
            for ij, w in terms.items():
                W[e[ij], 4 * r + col] = w
    c[[0, 5, 10, 15]] = 1.0
    return W, c


_K_FROM_M, _K_CONST = _k_map()


def quaternions_to_matrices(rotations_wxyz: np.ndarray) -> np.ndarray:
    """(..., 4) w,x,y,z quaternions (normalised here) -> (..., 3, 3) rotation matrices."""
    # the closed form (what scipy's Rotation.as_matrix computes), without importing scipy.spatial
    # (0.3-2 s at start-up on a loaded machine) and without its per-call overhead
    q = np.asarray(rotations_wxyz, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    m = np.empty(q.shape[:-1] + (3, 3))
    m[..., 0, 0] = 1 - 2 * (y * y + z * z)
    m[..., 0, 1] = 2 * (x * y - z * w)
    m[..., 0, 2] = 2 * (x * z + y * w)
    m[..., 1, 0] = 2 * (x * y + z * w)
    m[..., 1, 1] = 1 - 2 * (x * x + z * z)
    m[..., 1, 2] = 2 * (y * z - x * w)
    m[..., 2, 0] = 2 * (x * z - y * w)
    m[..., 2, 1] = 2 * (y * z + x * w)
    m[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return m


def global_rotations_positions(parents, rest_positions, rotations_wxyz=None, root_translation=None,
                               *, local_matrices: np.ndarray | None = None
                               ) -> tuple[np.ndarray, np.ndarray]:
    """Global rotations (..., J, 3, 3) and joint positions (..., J, 3) of a posed rig.

    Give the local rotations either as quaternions ``rotations_wxyz`` (..., J, 4) or as matrices
    ``local_matrices`` (..., J, 3, 3). ``root_translation`` is (..., 3) or None (zero).
    """
    kin = kinematics(parents, rest_positions)
    local = (quaternions_to_matrices(rotations_wxyz) if local_matrices is None
             else np.asarray(local_matrices, dtype=np.float64))
    n = len(kin.parents)
    if local.shape[-3] != n:
        raise ValueError(f"expected {n} joints, got rotations {local.shape}")
    g_rot = kin.global_rotations(local)
    g_pos = kin.positions(g_rot, root_translation)
    return g_rot, g_pos


def global_transforms(parents, rest_positions, rotations_wxyz, root_translation=None) -> np.ndarray:
    """(..., J, 4, 4) global joint transforms ``[G_j | p_j]`` of a posed rig (see module doc)."""
    g_rot, g_pos = global_rotations_positions(parents, rest_positions, rotations_wxyz, root_translation)
    out = np.zeros(g_rot.shape[:-2] + (4, 4))
    out[..., :3, :3] = g_rot
    out[..., :3, 3] = g_pos
    out[..., 3, 3] = 1.0
    return out


def skinning_matrices(parents, rest_positions, rotations_wxyz, root_translation=None,
                      dtype=np.float32) -> np.ndarray:
    """(..., J, 3, 4) linear-blend-skinning matrices ``global_j · inverse_bind_j``.

    A rest vertex ``v`` influenced by joint ``j`` goes to ``M_j[:, :3] @ v + M_j[:, 3]``.
    """
    g_rot, g_pos = global_rotations_positions(parents, rest_positions, rotations_wxyz, root_translation)
    rest = np.asarray(rest_positions, dtype=np.float64)
    out = np.empty(g_rot.shape[:-2] + (3, 4), dtype=dtype)
    out[..., :3] = g_rot
    out[..., 3] = g_pos - (g_rot @ rest[:, :, None])[..., 0]
    return out


def inverse_bind_matrices(rest_positions) -> np.ndarray:
    """(J, 4, 4) inverse bind matrices of a rig in this convention: translations by ``-rest``."""
    rest = np.asarray(rest_positions, dtype=np.float64)
    out = np.tile(np.eye(4), (len(rest), 1, 1))
    out[:, :3, 3] = -rest
    return out

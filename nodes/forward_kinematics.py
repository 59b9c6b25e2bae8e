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

Everything is vectorised over an optional leading batch axis (frames); the joint loop runs over
tree *levels* (joints of equal depth are composed together), so a 20-joint rig costs a handful of
small batched matrix products.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.spatial.transform import Rotation


@lru_cache(maxsize=64)
def _levels(parents: tuple[int, ...]) -> tuple[np.ndarray, ...]:
    """Joint indices grouped by depth (root level first); parents precede children."""
    depth = np.zeros(len(parents), dtype=np.int64)
    for j, p in enumerate(parents):
        if p >= j:
            raise ValueError(f"joint {j}: parent {p} must come before it")
        depth[j] = 0 if p < 0 else depth[p] + 1
    return tuple(np.flatnonzero(depth == d) for d in range(int(depth.max()) + 1))


def quaternions_to_matrices(rotations_wxyz: np.ndarray) -> np.ndarray:
    """(..., 4) w,x,y,z quaternions (normalised here) -> (..., 3, 3) rotation matrices."""
    q = np.asarray(rotations_wxyz, dtype=np.float64)
    flat = q.reshape(-1, 4)
    mats = Rotation.from_quat(flat, scalar_first=True).as_matrix()
    return mats.reshape(q.shape[:-1] + (3, 3))


def global_rotations_positions(parents, rest_positions, rotations_wxyz=None, root_translation=None,
                               *, local_matrices: np.ndarray | None = None
                               ) -> tuple[np.ndarray, np.ndarray]:
    """Global rotations (..., J, 3, 3) and joint positions (..., J, 3) of a posed rig.

    Give the local rotations either as quaternions ``rotations_wxyz`` (..., J, 4) or as matrices
    ``local_matrices`` (..., J, 3, 3). ``root_translation`` is (..., 3) or None (zero).
    """
    parents_t = tuple(int(p) for p in parents)
    rest = np.asarray(rest_positions, dtype=np.float64)
    local = (quaternions_to_matrices(rotations_wxyz) if local_matrices is None
             else np.asarray(local_matrices, dtype=np.float64))
    batch = local.shape[:-3]
    n = len(parents_t)
    if local.shape[-3] != n or rest.shape != (n, 3):
        raise ValueError(f"expected {n} joints, got rotations {local.shape} and rest {rest.shape}")
    parent_arr = np.asarray(parents_t)
    offsets = rest - rest[np.maximum(parent_arr, 0)]          # (J, 3), root row unused
    g_rot = np.empty(batch + (n, 3, 3))
    g_pos = np.empty(batch + (n, 3))
    levels = _levels(parents_t)
    for level in levels:
        par = parent_arr[level]
        if par[0] < 0:                                        # root level (one or more roots)
            g_rot[..., level, :, :] = local[..., level, :, :]
            g_pos[..., level, :] = rest[level]
            continue
        pr = g_rot[..., par, :, :]
        g_rot[..., level, :, :] = pr @ local[..., level, :, :]
        g_pos[..., level, :] = g_pos[..., par, :] + (pr @ offsets[level][..., None])[..., 0]
    if root_translation is not None:
        g_pos += np.asarray(root_translation, dtype=np.float64)[..., None, :]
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

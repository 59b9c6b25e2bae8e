"""A character posed for the depth simulator: the rig's mesh through the project's own skinning.

Reuses the pipeline's pieces (nothing re-implemented): :func:`nodes.rig.load_rig`,
:func:`nodes.skin.rig_weights.rig_weights` (artist weights when the rig ships them, else the
bone-heat weights the skin node computes, both cached next to the rig),
:func:`nodes.rig.forward_kinematics.skinning_matrices` and
:class:`nodes.skin.lbs.LinearBlendSkinner`. :meth:`Body.pose` gives the deformed vertices and the
15 NiTE joints *of this body* (the rig's landmarks, ``rig.yaml`` ``landmarks``, carried by the
posed joints) in the character frame; :meth:`Body.to_world` places both in the room.

Placement (character frame -> world, see :mod:`.camera` for the world): the character's up goes
to world +y with its sole (lowest rest vertex) on the floor, its forward to world −z (facing
the camera), and its rest pelvis, shifted by ``root_translation`` as the retarget computed it, to
``origin`` (x, z on the floor).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from messages.joint_sets import NITE15_JOINTS
from nodes.errors import UserError
from nodes.paths import resolve
from nodes.retarget.plan import camera_to_character
from nodes.rig import load_rig
from nodes.rig.forward_kinematics import global_rotations_positions, skinning_matrices
from nodes.skin.lbs import LinearBlendSkinner
from nodes.skin.rig_weights import rig_weights

from . import body_parts

WEIGHTS = ("auto", "artist", "heat")
#: Hair: head triangles this far above the HEAD landmark (m) return no depth with this probability.
HAIR_ABOVE_HEAD_M = 0.04
HAIR_DROPOUT = 0.35   # per pixel, before the correlation window (which fills isolated losses)


@dataclass
class PosedBody:
    vertices: np.ndarray    # (V, 3) float32
    joints: np.ndarray      # (15, 3) float64 NiTE-15 landmarks


class Body:
    """A rig with a mesh, ready to pose. ``weights``: auto (artist if the rig has them) | artist | heat."""

    def __init__(self, rig_path, weights: str = "auto"):
        if weights not in WEIGHTS:
            raise UserError(f"weights: expected one of {', '.join(WEIGHTS)}, got {weights!r}")
        self.rig = rig = load_rig(resolve(rig_path, "rig file"))
        if rig.mesh_path is None:
            raise UserError(f"{rig.path}: field 'mesh': expected a mesh file (the simulator renders the body)")
        method = ("artist" if rig.artist_weights is not None else "heat") if weights == "auto" else weights
        sw = rig_weights(rig, method)
        self.weights_method = method
        self.faces = np.ascontiguousarray(sw.faces, dtype=np.int32)
        self.rest_vertices = np.asarray(sw.vertices, dtype=np.float64)
        self.skinner = LinearBlendSkinner(sw.vertices, sw.indices, sw.weights, rig.n_joints)
        self.joint_parts = body_parts.joint_parts(rig)
        self.face_labels = body_parts.face_labels(self.faces, sw.dense, self.joint_parts)
        self.face_joints = np.argmax(sw.dense[self.faces].sum(axis=1), axis=1).astype(np.int32)
        lm = [rig.landmarks[n] for n in NITE15_JOINTS]
        self._lm_joint = np.array([m.joint for m in lm])
        self._lm_offset = np.array([m.position for m in lm]) - rig.rest_positions[self._lm_joint]
        self.sole_height = float((self.rest_vertices @ rig.up).min())
        self.C = camera_to_character(rig)           # p_char = C @ p_stage (performer facing -z)
        self.pelvis_rest = 0.5 * (rig.landmarks["L_HIP"].position + rig.landmarks["R_HIP"].position)
        # IR-absorbing hair: head triangles above the HEAD landmark (the top and back of the skull)
        centroid_h = (self.rest_vertices[self.faces].mean(axis=1) @ rig.up)
        head_h = float(rig.landmarks["HEAD"].position @ rig.up)
        hair = (self.face_labels == body_parts.LABEL["head"]) & (centroid_h > head_h + HAIR_ABOVE_HEAD_M)
        self.face_dropout = np.where(hair, HAIR_DROPOUT, 0.0).astype(np.float32)
        self.closed = _closed_outward(self.rest_vertices, self.faces)   # back faces may be culled
        self.identity = np.tile(np.array([1.0, 0.0, 0.0, 0.0]), (rig.n_joints, 1))

    @property
    def name(self) -> str:
        return self.rig.name

    def pose(self, rotations: np.ndarray | None = None, root_translation: np.ndarray | None = None) -> PosedBody:
        """Skinned vertices and NiTE-15 landmarks, character frame (rest pose if no rotations)."""
        q = self.identity if rotations is None else np.asarray(rotations, dtype=np.float64)
        tr = np.zeros(3) if root_translation is None else np.asarray(root_translation, dtype=np.float64)
        M = skinning_matrices(self.rig.parents, self.rig.rest_positions, q, tr)
        vertices, _ = self.skinner(M)
        G, pos = global_rotations_positions(self.rig.parents, self.rig.rest_positions, q, tr)
        c = self._lm_joint
        joints = pos[c] + np.einsum("nij,nj->ni", G[c], self._lm_offset)
        return PosedBody(vertices, joints)

    def joints(self, rotations: np.ndarray, root_translation: np.ndarray) -> np.ndarray:
        """(..., 15, 3) NiTE-15 landmarks, character frame, for a batch of poses (no skinning)."""
        G, pos = global_rotations_positions(self.rig.parents, self.rig.rest_positions,
                                            np.asarray(rotations, dtype=np.float64),
                                            np.asarray(root_translation, dtype=np.float64))
        c = self._lm_joint
        return pos[..., c, :] + np.einsum("...nij,nj->...ni", G[..., c, :, :], self._lm_offset)

    def world_transform(self, origin=(0.0, 0.0, 2.5)) -> tuple[np.ndarray, np.ndarray]:
        """(R, t) with ``p_world = R @ p_char + t``: see the module docstring."""
        R = self.C.T                                       # character -> stage (= world axes)
        up = self.rig.up
        rest_h = self.pelvis_rest - (self.pelvis_rest @ up) * up
        o = np.asarray(origin, dtype=np.float64)
        t = np.array([o[0], 0.0, o[2]]) - R @ (rest_h + self.sole_height * up)
        return R, t

    def to_world(self, posed: PosedBody, transform: tuple[np.ndarray, np.ndarray]) -> PosedBody:
        R, t = transform
        return PosedBody((posed.vertices @ R.T.astype(np.float32) + t.astype(np.float32)).astype(np.float32),
                         posed.joints @ R.T + t)


def _closed_outward(vertices: np.ndarray, faces: np.ndarray) -> bool:
    """A closed surface (after merging seam vertices) wound counter-clockwise seen from outside:
    then no back face can ever be seen and the rasterizer may skip them."""
    import trimesh
    m = trimesh.Trimesh(vertices, faces, process=True)
    return bool(m.is_watertight and m.is_winding_consistent and m.volume > 0)
